#include "app/history.h"

#include <stdexcept>
#include <utility>

namespace sb::app {
namespace {

class FunctionOperation final : public Operation {
 public:
  FunctionOperation(std::string label, std::function<void()> redo, std::function<void()> undo,
                    std::size_t bytes, std::function<void()> forget)
      : label_(std::move(label)),
        redo_(std::move(redo)),
        undo_(std::move(undo)),
        forget_(std::move(forget)),
        bytes_(bytes) {}
  const std::string& label() const override { return label_; }
  void redo() override { redo_(); }
  void undo() override { undo_(); }
  std::size_t bytes() const override { return bytes_; }
  void forget() override {
    if (forget_) {
      forget_();
    }
  }

 private:
  std::string label_;
  std::function<void()> redo_;
  std::function<void()> undo_;
  std::function<void()> forget_;
  std::size_t bytes_;
};

}  // namespace

std::unique_ptr<Operation> make_operation(std::string label, std::function<void()> redo,
                                          std::function<void()> undo, std::size_t bytes,
                                          std::function<void()> forget) {
  if (!redo || !undo) {
    throw std::invalid_argument("history: operation '" + label + "' needs both redo and undo");
  }
  return std::make_unique<FunctionOperation>(std::move(label), std::move(redo), std::move(undo),
                                             bytes, std::move(forget));
}

History::History(HistoryLimits limits) : limits_(limits) {
  if (limits_.max_operations == 0) {
    throw std::invalid_argument("history: max_operations = 0, expected at least 1");
  }
}

void History::record(std::unique_ptr<Operation> op) {
  if (!op) {
    throw std::invalid_argument("history: null operation");
  }
  for (const auto& u : undone_) {
    bytes_ -= u->bytes();
  }
  undone_.clear();
  bytes_ += op->bytes();
  done_.push_back(std::move(op));
  ++revision_;
  enforce_limits();
}

void History::perform(std::unique_ptr<Operation> op) {
  if (!op) {
    throw std::invalid_argument("history: null operation");
  }
  op->redo();
  record(std::move(op));
}

bool History::undo() {
  if (done_.empty()) {
    return false;
  }
  // Undo first, move after: an operation that throws stays where it was.
  done_.back()->undo();
  undone_.push_back(std::move(done_.back()));
  done_.pop_back();
  ++revision_;
  return true;
}

bool History::redo() {
  if (undone_.empty()) {
    return false;
  }
  undone_.back()->redo();
  done_.push_back(std::move(undone_.back()));
  undone_.pop_back();
  ++revision_;
  return true;
}

std::string History::next_undo_label() const { return done_.empty() ? "" : done_.back()->label(); }
std::string History::next_redo_label() const {
  return undone_.empty() ? "" : undone_.back()->label();
}

std::vector<std::string> History::labels() const {
  std::vector<std::string> out;
  out.reserve(done_.size());
  for (const auto& d : done_) {
    out.push_back(d->label());
  }
  return out;
}

void History::clear() {
  done_.clear();
  undone_.clear();
  bytes_ = 0;
  ++revision_;
}

void History::enforce_limits() {
  // Keep at least the newest operation, whatever it holds.
  while (done_.size() > 1 &&
         (done_.size() > limits_.max_operations || bytes_ > limits_.max_bytes)) {
    bytes_ -= done_.front()->bytes();
    done_.front()->forget();
    done_.pop_front();
    ++dropped_;
  }
}

}  // namespace sb::app
