#include "tool/preset.h"

#include <filesystem>
#include <limits>
#include <sstream>

#include "common/error.h"
#include "common/file_checks.h"
#include "sim/model.h"

namespace apb::tool {
namespace {

// Every leaf key of the table, dotted.
void CollectKeys(const toml::table& t, const std::string& prefix, std::vector<std::string>* out) {
  for (const auto& [k, v] : t) {
    const std::string key = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
    if (const toml::table* sub = v.as_table()) CollectKeys(*sub, key, out);
    else out->push_back(key);
  }
}

}  // namespace

Preset Preset::Load(const std::string& name_or_path) {
  std::string path = name_or_path;
  const bool is_path = name_or_path.find('/') != std::string::npos ||
                       name_or_path.ends_with(".toml");
  if (!is_path) path = sim::DataDir() + "/presets/" + name_or_path + ".toml";
  if (!std::filesystem::exists(path)) {
    std::string msg = "preset not found: " + path;
    if (!is_path) {
      msg += "; bundled presets:";
      const std::string dir = sim::DataDir() + "/presets";
      if (std::filesystem::exists(dir))
        for (const auto& e : std::filesystem::directory_iterator(dir))
          if (e.path().extension() == ".toml") msg += " " + e.path().stem().string();
    }
    throw Error(msg);
  }
  // a directory parses as an empty document, a FIFO never ends
  RequireRegularFile(path, "preset");
  try {
    return Preset(toml::parse_file(path), path);
  } catch (const toml::parse_error& e) {
    throw Error("preset " + path + ": line " + std::to_string(e.source().begin.line) + ": " +
                std::string(e.description()));
  }
}

Preset Preset::FromString(const std::string& text, const std::string& source) {
  try {
    return Preset(toml::parse(text, source), source);
  } catch (const toml::parse_error& e) {
    throw Error("preset " + source + ": line " + std::to_string(e.source().begin.line) + ": " +
                std::string(e.description()));
  }
}

Preset Preset::LoadWithOverrides(const std::string& name_or_path,
                                 const std::vector<std::string>& assignments,
                                 const std::string& section) {
  Preset p = name_or_path.empty() ? FromString("", "(none)") : Load(name_or_path);
  for (const std::string& a : assignments) p.Override(section, a);
  if (!assignments.empty()) p.source_ += " with --set overrides";
  return p;
}

void Preset::Override(const std::string& section, const std::string& assignment) {
  auto fail = [&](const std::string& what) -> void {
    throw Error("--set '" + assignment + "': " + what);
  };
  const size_t eq = assignment.find('=');
  if (eq == std::string::npos) fail("expected key=value");
  const std::string key = assignment.substr(0, eq), value = assignment.substr(eq + 1);
  if (key.empty() || key.find_first_not_of("abcdefghijklmnopqrstuvwxyz0123456789_.") !=
                         std::string::npos || key.front() == '.' || key.back() == '.') {
    fail("the key must be a dotted name like td3.critic_lr");
  }
  if (value.empty()) fail("no value");
  // a TOML value if it parses as one, else the text as a string (explore=param)
  toml::table parsed;
  try {
    parsed = toml::parse("v = " + value);
  } catch (const toml::parse_error&) {
    parsed.insert_or_assign("v", value);
  }
  const std::string path = section.empty() ? key : section + "." + key;
  toml::table* t = &table_;
  size_t begin = 0;
  while (true) {
    const size_t dot = path.find('.', begin);
    const std::string part = path.substr(begin, dot - begin);
    if (dot == std::string::npos) {
      t->insert_or_assign(part, *parsed.get("v"));
      return;
    }
    toml::node* child = t->get(part);
    if (child == nullptr) child = &t->insert_or_assign(part, toml::table{}).first->second;
    if (!child->is_table()) fail("'" + path.substr(0, dot) + "' is a value, not a section");
    t = child->as_table();
    begin = dot + 1;
  }
}

void Preset::Fail(const std::string& key, const std::string& what) const {
  throw Error("preset " + source_ + ": key '" + key + "': " + what);
}

const toml::node* Preset::Find(const std::string& key) {
  const toml::node* n = table_.at_path(key).node();
  if (n) used_.insert(key);
  return n;
}

void Preset::Get(const std::string& key, double* out) {
  if (const toml::node* n = Find(key)) {
    if (auto v = n->value<double>()) *out = *v;  // integers convert too
    else Fail(key, "expected a number");
  }
}

void Preset::Get(const std::string& key, float* out) {
  double v = *out;
  Get(key, &v);
  *out = static_cast<float>(v);
}

void Preset::Get(const std::string& key, int64_t* out) {
  if (const toml::node* n = Find(key)) {
    if (!n->is_integer()) Fail(key, "expected an integer");
    *out = n->as_integer()->get();
  }
}

void Preset::Get(const std::string& key, int* out) {
  int64_t v = *out;
  Get(key, &v);
  if (v < std::numeric_limits<int>::min() || v > std::numeric_limits<int>::max())
    Fail(key, "integer out of range");
  *out = static_cast<int>(v);
}

void Preset::Get(const std::string& key, uint64_t* out) {
  int64_t v = static_cast<int64_t>(*out);
  Get(key, &v);
  if (v < 0) Fail(key, "must be >= 0");
  *out = static_cast<uint64_t>(v);
}

void Preset::Get(const std::string& key, bool* out) {
  if (const toml::node* n = Find(key)) {
    if (!n->is_boolean()) Fail(key, "expected true or false");
    *out = n->as_boolean()->get();
  }
}

void Preset::Get(const std::string& key, std::string* out) {
  if (const toml::node* n = Find(key)) {
    if (!n->is_string()) Fail(key, "expected a string");
    *out = n->as_string()->get();
  }
}

void Preset::Get(const std::string& key, std::vector<double>* out) {
  if (const toml::node* n = Find(key)) {
    const toml::array* a = n->as_array();
    if (!a) Fail(key, "expected an array of numbers");
    out->clear();
    for (const auto& e : *a) {
      auto v = e.value<double>();
      if (!v) Fail(key, "expected an array of numbers");
      out->push_back(*v);
    }
  }
}

void Preset::Get(const std::string& key, std::vector<int64_t>* out) {
  if (const toml::node* n = Find(key)) {
    const toml::array* a = n->as_array();
    if (!a) Fail(key, "expected an array of integers");
    out->clear();
    for (const auto& e : *a) {
      if (!e.is_integer()) Fail(key, "expected an array of integers");
      out->push_back(e.as_integer()->get());
    }
  }
}

void Preset::CheckAllKeysUsed(const std::vector<std::string>& ignored) const {
  std::vector<std::string> keys;
  CollectKeys(table_, "", &keys);
  auto skipped = [&](const std::string& key) {
    for (const auto& section : ignored)
      if (key.starts_with(section + ".")) return true;
    return false;
  };
  std::string unknown;
  for (const auto& k : keys)
    if (!used_.count(k) && !skipped(k)) unknown += (unknown.empty() ? "" : ", ") + k;
  if (!unknown.empty()) throw Error("preset " + source_ + ": unknown key(s): " + unknown);
}

std::string FirstTomlDifference(const std::string& there, const std::string& here) {
  std::istringstream a(there), b(here);
  std::string la, lb, table;
  while (true) {
    const bool more_a = static_cast<bool>(std::getline(a, la));
    const bool more_b = static_cast<bool>(std::getline(b, lb));
    if (!more_a && !more_b) return "";
    if (!more_a) la = "(nothing)";
    if (!more_b) lb = "(nothing)";
    if (la != lb)
      return (table.empty() ? "" : table + " ") + "'" + la + "' there, '" + lb + "' here";
    if (la.starts_with("[")) table = la;
  }
}

}  // namespace apb::tool
