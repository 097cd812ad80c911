// Presets: TOML files of experiment settings (data/presets/<name>.toml, or any path). Reads are
// typed and checked; keys nobody read are reported as errors, so a typo never passes silently.
// Every error names the file and the key.
#pragma once

#include <cstdint>
#include <set>
#include <string>
#include <vector>

#include <toml++/toml.h>

#include "common/config_fields.h"

namespace apb::tool {

class Preset {
 public:
  // `name_or_path`: a file path (contains '/' or ends in .toml) or a bundled preset name.
  static Preset Load(const std::string& name_or_path);
  static Preset FromString(const std::string& text, const std::string& source);
  // A preset (or none, if `name_or_path` is empty) with command-line overrides applied: each
  // of `assignments` is "key=value" (dotted key, relative to `section`; value a TOML value,
  // or a bare word taken as a string), e.g. "td3.critic_lr=0.05", "explore=param".
  static Preset LoadWithOverrides(const std::string& name_or_path,
                                  const std::vector<std::string>& assignments,
                                  const std::string& section);

  // If `key` (dotted: "td3.batch_size") is present, converts it into *out; a wrong type or a
  // value out of the type's range throws.
  void Get(const std::string& key, double* out);
  void Get(const std::string& key, float* out);
  void Get(const std::string& key, int64_t* out);
  void Get(const std::string& key, int* out);
  void Get(const std::string& key, uint64_t* out);
  void Get(const std::string& key, bool* out);
  void Get(const std::string& key, std::string* out);
  void Get(const std::string& key, std::vector<double>* out);
  void Get(const std::string& key, std::vector<int64_t>* out);

  // Throws listing every key of the file that no Get asked for, except the keys below the
  // `ignored` sections (another command's part of a shared preset, e.g. "adapt").
  void CheckAllKeysUsed(const std::vector<std::string>& ignored = {}) const;
  const std::string& source() const { return source_; }
  // Whether the file has a table [name] (a command that reads one of several sections checks).
  bool HasSection(const std::string& name) const { return table_[name].is_table(); }
  // Throws apb::Error "<source>: key '<key>': <what>".
  [[noreturn]] void Fail(const std::string& key, const std::string& what) const;

 private:
  Preset(toml::table table, std::string source)
      : table_(std::move(table)), source_(std::move(source)) {}
  const toml::node* Find(const std::string& key);
  void Override(const std::string& section, const std::string& assignment);

  toml::table table_;
  std::string source_;
  std::set<std::string> used_;
};

// The first line where two TOML documents differ ("[table] 'a line' there, 'b line' here"), or
// "" if they are the same: what a check of one config against a recorded one reports.
std::string FirstTomlDifference(const std::string& there, const std::string& here);

// Reads the fields of a config's field table (common/config_fields.h) from a preset, below
// `section` ("adapt": adapt.steps, adapt.td3.batch_size, ...); absent keys keep their value,
// and a value outside the field's spec fails naming the file and the key.
class PresetReader : public config_fields::Prefix {
 public:
  PresetReader(Preset& preset, const std::string& section)
      : preset_(preset), base_(section.empty() ? "" : section + ".") {}
  template <class T>
  void Field(const char* name, T& value, const FieldSpec& spec) {
    const std::string key = base_ + Key(name);
    preset_.Get(key, &value);
    const std::string why = config_fields::Violation(value, spec);
    if (!why.empty()) preset_.Fail(key, config_fields::Format(value) + " " + why);
  }
  template <class Sub>
  void Section(const char* name, Sub& sub) {
    Enter(name, sub, *this);
  }

 private:
  Preset& preset_;
  std::string base_;
};

template <class Config>
void ApplyPreset(Preset& preset, Config* config, const std::string& section = "") {
  PresetReader reader(preset, section);
  VisitFields(*config, reader);
}

}  // namespace apb::tool
