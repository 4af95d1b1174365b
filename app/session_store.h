// The session document on disk: save, load, autosave and recovery (DESIGN.md, "Sessions and
// history").
//
// A saved session is a folder:
//   session.json   {"format": "sculptbench-session", "version": 1, "generation": G,
//                   "time_s": t, "calibration": "..." | null, "tools": {...},
//                   "meshes": [{"name": "...", "file": "NAME.G.om"}, ...],
//                   "metaballs": "metaballs.G.json" | null,
//                   "history": ["label", ...]}
//   NAME.G.om      each named mesh, OpenMesh's native format (double precision, exact)
//   metaballs.G.json  the metaball session (app/metaball_session.h), when there is one
// A save writes the new generation's files first (each atomically), then session.json
// atomically, then removes files of older generations: a crash at any moment leaves a folder
// whose session.json names complete files of one generation, so loading gives either the old
// or the new session, never a mix or a broken one.
//
// A save removes only what the previous session.json named and the temporary files of saves
// that died: anything else in the folder is left alone. A SessionLock keeps a second process
// from working in the same folder at once.
//
// The Autosaver saves at an interval of session time when the history says the document changed,
// and once more on exit; `--recover` loads its folder. An autosave that fails (a full disk) is
// reported and tried again at the next interval: the session goes on, the folder keeps the last
// good save.
//
// Threading: the simulation thread (it owns the document); saving does file I/O on that thread.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "app/metaball_session.h"
#include "modeling/mesh/mesh.h"

namespace sb::app {

// The session document's name in a session folder.
inline constexpr const char* kSessionFile = "session.json";

inline constexpr const char* kSessionFormat = "sculptbench-session";
inline constexpr int kSessionVersion = 1;

struct SessionDocument {
  std::map<std::string, modeling::TriMesh> meshes;  // names: letters, digits, '_' and '-'
  std::optional<MetaballSession> metaballs;
  nlohmann::json tools = nlohmann::json::object();  // tool settings, as each tool writes them
  std::string calibration_file;                     // the calibration in use; empty for none
  double time_s = 0.0;                              // session clock when saved
  std::vector<std::string> history;                 // labels of the undo stack, for the record
  // Top-level fields of a loaded session.json this version does not know, written back as
  // they were.
  nlohmann::json extra = nlohmann::json::object();
};

// Writes the session into dir (created if missing) as described above; returns the generation
// written. Throws std::invalid_argument for a bad mesh name, std::runtime_error for I/O failures
// (the folder then still holds the previous session).
std::uint64_t save_session(const SessionDocument& doc, const std::filesystem::path& dir);

// Reads dir/session.json and the files it names. Throws std::invalid_argument
// "<file>: <field> = <value>, expected <what>" for a missing or invalid session.
SessionDocument load_session(const std::filesystem::path& dir);

// Holds a session folder for this process while it works in it: a second process asking for the
// same folder is refused, instead of both saving into it (each save would remove the other's
// files). An flock on DIR/.sculptbench-lock, which the system releases however the process ends.
class SessionLock {
 public:
  // Creates dir if missing. Throws std::invalid_argument "<dir>: in use by another sculptbench
  // session (process N)..." when another process holds it, and when dir cannot be made (with
  // the reason) or is not writable; std::runtime_error when the lock file cannot be made.
  explicit SessionLock(const std::filesystem::path& dir);
  ~SessionLock();
  SessionLock(const SessionLock&) = delete;
  SessionLock& operator=(const SessionLock&) = delete;

 private:
  int fd_ = -1;
};

class Autosaver {
 public:
  // Throws std::invalid_argument for interval_s <= 0 or not finite.
  Autosaver(std::filesystem::path dir, double interval_s);

  // The document at this revision is what the folder holds (a recovered session): nothing to
  // save until it changes.
  void mark_saved(std::uint64_t revision, double now_s);
  // Whether tick would save now (so that the caller builds the document only then).
  bool due(double now_s, std::uint64_t revision) const {
    return saved_revision_ != revision && now_s - last_save_s_ >= interval_s_;
  }
  // Saves when the document changed since the last save (revision differs) and interval_s of
  // session time has passed since then. Returns true when it saved. A save that fails is
  // counted (failures(), last_error()) and tried again interval_s later; it does not throw.
  bool tick(double now_s, std::uint64_t revision, const SessionDocument& doc);
  // Saves now, changed or not (the user asked): true when it saved; a failure as in tick.
  bool save_now(double now_s, std::uint64_t revision, const SessionDocument& doc);
  // Saves now if anything changed since the last save (on exit). Returns true when it saved.
  // Throws std::runtime_error when that save fails (the folder keeps the last good one).
  bool flush(std::uint64_t revision, const SessionDocument& doc);

  const std::filesystem::path& dir() const { return dir_; }
  int saves() const { return saves_; }
  int failures() const { return failures_; }
  const std::string& last_error() const { return last_error_; }

 private:
  bool try_save(double now_s, std::uint64_t revision, const SessionDocument& doc);

  std::filesystem::path dir_;
  double interval_s_;
  double last_save_s_ = 0.0;
  std::optional<std::uint64_t> saved_revision_;
  int saves_ = 0;
  int failures_ = 0;
  std::string last_error_;
};

}  // namespace sb::app
