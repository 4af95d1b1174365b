// The session's one history (DESIGN.md, "Sessions and history"): every modeling operation of
// every tool is recorded here as an Operation that can be undone and redone, so undo and redo
// work alike for metaballs, surface flow and scraping, in the order the user did things.
//
// Tools in modeling/ expose what an operation needs (the flow mutation layer's exact undo, or a
// value to snapshot); app/ wraps that in an Operation and records it. The two kinds used so far:
//   - make_operation(label, redo, undo, bytes, forget): the tool keeps its own exact change record
//     (for example MeshEditor::undo/redo for the flow and scraping tools: editor_operation below,
//     the history then the only limit on what can be undone);
//   - make_snapshot_operation(label, target, before): a small document (a metaball session) whose
//     value before and after is kept.
//
// Limits: at most max_operations entries and max_bytes of what operations report holding; the
// oldest are dropped first (it can then no longer be undone). Recording a new operation drops the
// redo branch.
//
// Threading: a History belongs to the simulation thread, like the document it edits.
#pragma once

#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace sb::app {

class Operation {
 public:
  virtual ~Operation() = default;
  virtual const std::string& label() const = 0;
  // Applies the operation again (after an undo, or the first time through History::perform).
  virtual void redo() = 0;
  // Returns the document to its state before the operation.
  virtual void undo() = 0;
  // Memory the operation holds (for the history's budget), bytes; the same for its lifetime.
  virtual std::size_t bytes() const { return 0; }
  // Called when the history drops the operation for its limits (it will never be undone): a
  // tool whose own change log holds the undo data frees it there.
  virtual void forget() {}
};

// forget as in Operation::forget (empty: nothing to free).
std::unique_ptr<Operation> make_operation(std::string label, std::function<void()> redo,
                                          std::function<void()> undo, std::size_t bytes = 0,
                                          std::function<void()> forget = {});

// An operation over a copyable value: `target` already holds the new value; undo puts `before`
// back, redo the new value again. bytes is sizeof(T) twice unless given.
template <class T>
std::unique_ptr<Operation> make_snapshot_operation(std::string label, T& target, T before,
                                                   std::size_t bytes = 2 * sizeof(T)) {
  auto after = std::make_shared<T>(target);
  auto old = std::make_shared<T>(std::move(before));
  T* t = &target;
  return make_operation(
      std::move(label), [t, after] { *t = *after; }, [t, old] { *t = *old; }, bytes);
}

struct HistoryLimits {
  std::size_t max_operations = 256;
  std::size_t max_bytes = std::size_t{512} << 20;
};

class History {
 public:
  explicit History(HistoryLimits limits = {});

  // Records an operation whose effect the tool has already applied.
  void record(std::unique_ptr<Operation> op);
  // Applies op (its redo()) and records it.
  void perform(std::unique_ptr<Operation> op);

  // false when there is nothing to undo / redo.
  bool undo();
  bool redo();

  std::size_t undo_depth() const { return done_.size(); }
  std::size_t redo_depth() const { return undone_.size(); }
  // Labels of what undo / redo would do next; empty when there is none.
  std::string next_undo_label() const;
  std::string next_redo_label() const;
  // Labels of the undo stack, oldest first.
  std::vector<std::string> labels() const;
  std::size_t bytes() const { return bytes_; }
  // Changes with every record, undo and redo: the autosave saves when it differs from the
  // revision it last saved.
  std::uint64_t revision() const { return revision_; }
  // Operations dropped because of the limits since the history was created.
  std::size_t dropped() const { return dropped_; }
  void clear();

 private:
  void enforce_limits();

  HistoryLimits limits_;
  std::deque<std::unique_ptr<Operation>> done_;  // oldest first
  std::vector<std::unique_ptr<Operation>> undone_;  // next redo last
  std::size_t bytes_ = 0;
  std::uint64_t revision_ = 0;
  std::size_t dropped_ = 0;
};

}  // namespace sb::app
