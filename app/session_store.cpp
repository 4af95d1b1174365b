#include "app/session_store.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <limits>
#include <set>
#include <stdexcept>
#include <string_view>

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <unistd.h>

#include "app/atomic_file.h"
#include "app/json_input.h"
#include "modeling/mesh/mesh_io.h"
#include "modeling/shown.h"

namespace sb::app {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

bool valid_name(const std::string& name) {
  if (name.empty() || name.size() > 64) {
    return false;
  }
  for (const char c : name) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '-';
    if (!ok) {
      return false;
    }
  }
  return true;
}

[[noreturn]] void bad(const fs::path& file, const std::string& field, const std::string& value,
                      const std::string& expected) {
  throw std::invalid_argument(file.string() + ": " + field + " = " + value + ", expected " +
                              expected);
}

// A plain file name: no directories, no way out of the folder.
bool plain_file_name(const std::string& name) {
  return !name.empty() && name.find('/') == std::string::npos && name != "." && name != "..";
}

// A file name inside the session folder: no directories, no way out of it.
fs::path member(const fs::path& dir, const fs::path& file, const std::string& field,
                const json& value) {
  if (!value.is_string()) {
    bad(file, field, json_excerpt(value), "a file name");
  }
  const std::string name = value.get<std::string>();
  if (!plain_file_name(name)) {
    bad(file, field, json_excerpt(value), "a file name inside the session folder");
  }
  const fs::path p = dir / name;
  if (!fs::is_regular_file(p)) {
    bad(file, field, json_excerpt(value), "an existing file in " + dir.string());
  }
  return p;
}

// What the folder's current session.json says: its generation (0 when there is none, or it
// cannot be read) and the files it names (the only files a save may remove later).
struct SavedState {
  std::uint64_t generation = 0;
  std::set<std::string> files;
};

SavedState saved_state(const fs::path& dir) {
  SavedState st;
  std::error_code ec;
  if (!fs::is_regular_file(dir / kSessionFile, ec)) {
    return st;
  }
  try {
    const json j = read_json_file((dir / kSessionFile).string(), "the saved session");
    if (!j.is_object()) {
      return st;
    }
    if (j.contains("generation") && j["generation"].is_number_unsigned()) {
      st.generation = j["generation"].get<std::uint64_t>();
    }
    const auto add = [&](const json& v) {
      if (v.is_string()) {
        const std::string name = v.get<std::string>();
        if (plain_file_name(name) && name != kSessionFile) {
          st.files.insert(name);
        }
      }
    };
    if (j.contains("metaballs")) {
      add(j["metaballs"]);
    }
    if (j.contains("meshes") && j["meshes"].is_array()) {
      for (const json& m : j["meshes"]) {
        if (m.is_object() && m.contains("file")) {
          add(m["file"]);
        }
      }
    }
  } catch (const std::exception&) {
    // An unreadable session is replaced by the new one; it names nothing to remove.
  }
  return st;
}

// "G" of a generation: a whole number from 1 without leading zeros, as save_session writes it.
bool generation_text(std::string_view text) {
  return !text.empty() && text.size() <= 20 && text[0] != '0' &&
         std::all_of(text.begin(), text.end(), [](char c) { return c >= '0' && c <= '9'; });
}

// A name a save writes: session.json, NAME.G.om or metaballs.G.json.
bool saved_file_name(std::string_view name) {
  if (name == kSessionFile) {
    return true;
  }
  const auto generation_file = [&](std::string_view stem, std::string_view ext) {
    if (!name.ends_with(ext) || name.size() <= ext.size()) {
      return false;
    }
    const std::string_view rest = name.substr(0, name.size() - ext.size());
    const std::size_t dot = rest.rfind('.');
    return dot != std::string_view::npos && generation_text(rest.substr(dot + 1)) &&
           (stem.empty() ? valid_name(std::string(rest.substr(0, dot)))
                         : rest.substr(0, dot) == stem);
  };
  return generation_file("metaballs", ".json") || generation_file("", ".om");
}

// A temporary file that an atomic write of a save by this process, or by one that has ended,
// left in the folder: ".NAME.tmp-PID" (write_file_atomically) or ".STEM.tmp-PID.EXT"
// (write_mesh), where NAME or STEM.EXT is a name a save writes. Another live process's is left
// alone, and so is any other file: a user's own ".notes.txt.tmp-123" or ".scan.tmp-123.om" is
// not a save's.
bool stale_temporary(const std::string& name) {
  const std::size_t at = name.find(".tmp-");
  if (!name.starts_with(".") || at == std::string::npos) {
    return false;
  }
  std::size_t end = at + 5;
  long long pid = 0;
  while (end < name.size() && name[end] >= '0' && name[end] <= '9' && pid < (1LL << 40)) {
    pid = 10 * pid + (name[end] - '0');
    ++end;
  }
  if (end == at + 5 || (end < name.size() && name[end] != '.')) {
    return false;
  }
  // The name the temporary stood in for: what precedes ".tmp-PID", and the extension after it.
  const std::string target = name.substr(1, at - 1) + name.substr(end);
  if (!saved_file_name(target)) {
    return false;
  }
  if (pid == ::getpid()) {
    return true;
  }
  return pid > 0 && pid <= std::numeric_limits<pid_t>::max() &&
         ::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH;
}

}  // namespace

std::uint64_t save_session(const SessionDocument& doc, const fs::path& dir) {
  for (const auto& [name, mesh] : doc.meshes) {
    if (!valid_name(name)) {
      throw std::invalid_argument("session: mesh name '" + name +
                                  "', expected 1-64 letters, digits, '_' or '-'");
    }
  }
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) {
    throw std::runtime_error(dir.string() + ": cannot create the session folder");
  }
  const SavedState before = saved_state(dir);
  // The next generation whose files collide with none the current session.json names: one
  // edited by hand (a generation behind its files, or at the counter's end) would otherwise have
  // the new save replace the very files it still names before it is replaced itself.
  std::uint64_t gen = before.generation + 1;
  const auto taken = [&](std::uint64_t k) {
    if (k == 0) {
      return true;
    }
    const std::string n = "." + std::to_string(k) + ".";
    for (const std::string& f : before.files) {
      if (f.find(n) != std::string::npos) {
        return true;
      }
    }
    return false;
  };
  while (taken(gen)) {
    ++gen;
  }
  const std::string g = std::to_string(gen);
  json j = doc.extra;  // what the document holds that this version does not know, as it was
  j["format"] = kSessionFormat;
  j["version"] = kSessionVersion;
  j["generation"] = gen;
  j["time_s"] = doc.time_s;
  j["calibration"] = doc.calibration_file.empty() ? json(nullptr) : json(doc.calibration_file);
  j["tools"] = doc.tools;
  j["history"] = doc.history;
  std::set<std::string> keep = {kSessionFile};
  json meshes = json::array();
  for (const auto& [name, mesh] : doc.meshes) {
    const std::string file = name + "." + g + ".om";
    modeling::write_mesh(mesh, dir / file);  // atomic
    meshes.push_back({{"name", name}, {"file", file}});
    keep.insert(file);
  }
  j["meshes"] = meshes;
  if (doc.metaballs) {
    const std::string file = "metaballs." + g + ".json";
    save_metaball_session(*doc.metaballs, dir / file);
    j["metaballs"] = file;
    keep.insert(file);
  } else {
    j["metaballs"] = nullptr;
  }
  write_file_atomically(dir / kSessionFile, j.dump(2) + "\n");
  // Only now are the older generation's files unreferenced. Only those (the files the previous
  // session.json named) and stale temporaries are removed: whatever else the folder holds is
  // the user's.
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    const bool ours = before.files.count(name) != 0 || stale_temporary(name);
    if (ours && keep.count(name) == 0 && entry.is_regular_file()) {
      fs::remove(entry.path(), ec);
    }
  }
  sync_folder(dir);
  return gen;
}

SessionDocument load_session(const fs::path& dir) {
  const fs::path file = dir / kSessionFile;
  const json j = read_json_file(file.string(), "a saved session (none is saved here)");
  if (!j.is_object()) {
    bad(file, "(document)", json_excerpt(j, 40), "a JSON object");
  }
  if (j.value("format", json()) != kSessionFormat) {
    bad(file, "format", json_excerpt(j.value("format", json())),
        std::string("\"") + kSessionFormat + "\"");
  }
  if (!j.contains("version") || !j["version"].is_number_integer() ||
      j["version"].get<long long>() != kSessionVersion) {
    bad(file, "version", json_excerpt(j.value("version", json())), std::to_string(kSessionVersion));
  }
  SessionDocument doc;
  if (j.contains("generation") &&
      (!j["generation"].is_number_unsigned() || j["generation"].get<std::uint64_t>() == 0)) {
    bad(file, "generation", json_excerpt(j.value("generation", json())),
        "the count of saves, a whole number from 1");
  }
  if (!j.contains("time_s") || !j["time_s"].is_number() ||
      !std::isfinite(j["time_s"].get<double>()) || j["time_s"].get<double>() < 0.0) {
    bad(file, "time_s", json_excerpt(j.value("time_s", json())),
        "a finite number of seconds, at least 0");
  }
  // Fields this version does not know are kept and written back by the next save (a later
  // version's, or the user's own).
  static const std::set<std::string> kKnown = {"format",  "version",     "generation",
                                               "time_s",  "calibration", "tools",
                                               "history", "meshes",      "metaballs"};
  for (const auto& [key, value] : j.items()) {
    if (kKnown.count(key) == 0) {
      doc.extra[key] = value;
    }
  }
  doc.time_s = j["time_s"].get<double>();
  if (j.contains("calibration") && !j["calibration"].is_null()) {
    if (!j["calibration"].is_string()) {
      bad(file, "calibration", json_excerpt(j["calibration"]), "a path or null");
    }
    doc.calibration_file = j["calibration"].get<std::string>();
  }
  if (j.contains("tools")) {
    if (!j["tools"].is_object()) {
      bad(file, "tools", json_excerpt(j["tools"], 40), "an object");
    }
    doc.tools = j["tools"];
  }
  if (j.contains("history")) {
    if (!j["history"].is_array()) {
      bad(file, "history", json_excerpt(j["history"], 40), "an array of labels");
    }
    for (std::size_t i = 0; i < j["history"].size(); ++i) {
      if (!j["history"][i].is_string()) {
        bad(file, "history[" + std::to_string(i) + "]", json_excerpt(j["history"][i]), "a string");
      }
      doc.history.push_back(j["history"][i].get<std::string>());
    }
  }
  if (!j.contains("meshes") || !j["meshes"].is_array()) {
    bad(file, "meshes", json_excerpt(j.value("meshes", json()), 40), "an array");
  }
  for (std::size_t i = 0; i < j["meshes"].size(); ++i) {
    const json& m = j["meshes"][i];
    const std::string field = "meshes[" + std::to_string(i) + "]";
    if (!m.is_object() || !m.contains("name") || !m["name"].is_string() ||
        !valid_name(m["name"].get<std::string>())) {
      bad(file, field + ".name",
          m.is_object() ? json_excerpt(m.value("name", json())) : json_excerpt(m),
          "1-64 letters, digits, '_' or '-'");
    }
    const std::string name = m["name"].get<std::string>();
    if (doc.meshes.count(name) != 0) {
      bad(file, field + ".name", json_excerpt(m["name"]), "a name not used before");
    }
    const fs::path p = member(dir, file, field + ".file", m.value("file", json()));
    try {
      doc.meshes.emplace(name, modeling::read_mesh(p));
    } catch (const std::exception& e) {
      bad(file, field + ".file", json_excerpt(m["file"]),
          std::string("a readable mesh (") + e.what() + ")");
    }
  }
  if (j.contains("metaballs") && !j["metaballs"].is_null()) {
    doc.metaballs = load_metaball_session(member(dir, file, "metaballs", j["metaballs"]));
  }
  return doc;
}

Autosaver::Autosaver(fs::path dir, double interval_s) : dir_(std::move(dir)), interval_s_(interval_s) {
  if (!(interval_s > 0.0) || !std::isfinite(interval_s)) {
    throw std::invalid_argument("autosave interval = " + modeling::shown(interval_s) +
                                " s, expected a finite number > 0");
  }
}

bool Autosaver::try_save(double now_s, std::uint64_t revision, const SessionDocument& doc) {
  last_save_s_ = now_s;  // a failure is tried again an interval later, not every frame
  try {
    save_session(doc, dir_);
  } catch (const std::runtime_error& e) {
    ++failures_;
    last_error_ = e.what();
    return false;
  }
  saved_revision_ = revision;
  ++saves_;
  return true;
}

void Autosaver::mark_saved(std::uint64_t revision, double now_s) {
  saved_revision_ = revision;
  last_save_s_ = now_s;
}

bool Autosaver::tick(double now_s, std::uint64_t revision, const SessionDocument& doc) {
  return due(now_s, revision) && try_save(now_s, revision, doc);
}

bool Autosaver::save_now(double now_s, std::uint64_t revision, const SessionDocument& doc) {
  return try_save(now_s, revision, doc);
}

bool Autosaver::flush(std::uint64_t revision, const SessionDocument& doc) {
  if (saved_revision_ == revision) {
    return false;
  }
  save_session(doc, dir_);
  saved_revision_ = revision;
  ++saves_;
  return true;
}

namespace {
constexpr const char* kLockFile = ".sculptbench-lock";
}  // namespace

SessionLock::SessionLock(const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) {
    throw std::invalid_argument(
        dir.string() + ": cannot create the session folder" +
        (ec ? " (" + ec.message() + ")" : std::string(" (a file stands in its place)")) +
        "; expected a folder the session can save into");
  }
  // A folder the session cannot write is refused before any work (it ran to its end, every save
  // failing, and exited with code 1).
  if (::access(dir.c_str(), W_OK | X_OK) != 0) {
    throw std::invalid_argument(dir.string() + ": the session folder is not writable (" +
                                std::strerror(errno) +
                                "); expected a folder the session can save into");
  }
  const fs::path file = dir / kLockFile;
  fd_ = ::open(file.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) {
    throw std::runtime_error(file.string() + ": cannot create the session's lock file (" +
                             std::strerror(errno) + ")");
  }
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int why = errno;
    char text[32] = {};
    const ssize_t n = ::pread(fd_, text, sizeof text - 1, 0);
    ::close(fd_);
    fd_ = -1;
    if (why == EWOULDBLOCK) {
      const std::string pid = n > 0 ? std::string(text, static_cast<std::size_t>(n)) : "?";
      throw std::invalid_argument(dir.string() +
                                  ": in use by another sculptbench session (process " + pid +
                                  "); expected a folder no other session is working in");
    }
    throw std::runtime_error(file.string() + ": cannot lock the session folder (" +
                             std::strerror(why) + ")");
  }
  const std::string pid = std::to_string(::getpid());
  if (::ftruncate(fd_, 0) == 0) {
    [[maybe_unused]] const ssize_t w = ::pwrite(fd_, pid.data(), pid.size(), 0);
  }
}

SessionLock::~SessionLock() {
  if (fd_ >= 0) {
    ::close(fd_);  // releases the flock
  }
}

}  // namespace sb::app
