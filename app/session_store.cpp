#include "app/session_store.h"

#include <cmath>
#include <fstream>
#include <set>
#include <stdexcept>

#include "app/atomic_file.h"
#include "app/json_input.h"
#include "modeling/mesh/mesh_io.h"

namespace sb::app {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr const char* kSessionFile = "session.json";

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

// A file name inside the session folder: no directories, no way out of it.
fs::path member(const fs::path& dir, const fs::path& file, const std::string& field,
                const json& value) {
  if (!value.is_string()) {
    bad(file, field, json_excerpt(value), "a file name");
  }
  const std::string name = value.get<std::string>();
  if (name.empty() || name.find('/') != std::string::npos || name == "." || name == "..") {
    bad(file, field, json_excerpt(value), "a file name inside the session folder");
  }
  const fs::path p = dir / name;
  if (!fs::is_regular_file(p)) {
    bad(file, field, json_excerpt(value), "an existing file in " + dir.string());
  }
  return p;
}

std::uint64_t current_generation(const fs::path& dir) {
  std::ifstream in(dir / kSessionFile);
  if (!in) {
    return 0;
  }
  try {
    const json j = json::parse(in);
    if (j.is_object() && j.contains("generation") && j["generation"].is_number_unsigned()) {
      return j["generation"].get<std::uint64_t>();
    }
  } catch (const json::exception&) {
    // An unreadable session is replaced by the new one.
  }
  return 0;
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
  const std::uint64_t gen = current_generation(dir) + 1;
  const std::string g = std::to_string(gen);
  json j;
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
  // Only now are the older generation's files unreferenced.
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    const bool temporary = name.starts_with(".") && name.find(".tmp-") != std::string::npos;
    const bool ours = temporary || name.ends_with(".om") || name.ends_with(".json");
    if (ours && keep.count(name) == 0 && entry.is_regular_file()) {
      fs::remove(entry.path(), ec);
    }
  }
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
      j["version"].get<int>() != kSessionVersion) {
    bad(file, "version", json_excerpt(j.value("version", json())), std::to_string(kSessionVersion));
  }
  SessionDocument doc;
  if (!j.contains("time_s") || !j["time_s"].is_number() ||
      !std::isfinite(j["time_s"].get<double>())) {
    bad(file, "time_s", json_excerpt(j.value("time_s", json())), "a finite number of seconds");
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
    throw std::invalid_argument("autosave interval = " + std::to_string(interval_s) +
                                " s, expected a finite number > 0");
  }
}

bool Autosaver::tick(double now_s, std::uint64_t revision, const SessionDocument& doc) {
  if (saved_revision_ == revision || now_s - last_save_s_ < interval_s_) {
    return false;
  }
  save_session(doc, dir_);
  saved_revision_ = revision;
  last_save_s_ = now_s;
  ++saves_;
  return true;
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

}  // namespace sb::app
