// One field table per config (architecture.md: a field is listed once). A config struct comes
// with a function template
//
//   template <class V> void VisitFields(MyConfig& c, V& v) {
//     v.Field("steps", c.steps, {.lo = 1, .hi = 1e12, .identity = false});
//     v.Section("td3", c.td3);  // a nested config: VisitFields(c.td3, v) under "td3."
//   }
//
// listing every settable field with its key, its allowed values and whether it belongs to a
// checkpoint's identity. Scalars come before sections (a TOML document needs them there).
// From that one table come the preset reader (tool/preset.h), the resolved-config writer and
// the checkpoint identity (ConfigToToml below), and the range checks (ValidateFields), so a
// field cannot be settable in one place and missing in another.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>
#include <string>
#include <type_traits>
#include <vector>

#include "common/error.h"

namespace apb {

// What a field may hold. Numbers (and every element of a list) must be finite and in
// [lo, hi] ((lo, hi] with lo_open); strings one of `choices` when given, else at least
// min_size characters; lists min_size to max_size elements.
struct FieldSpec {
  double lo = -std::numeric_limits<double>::max();
  double hi = std::numeric_limits<double>::max();
  bool lo_open = false;
  std::vector<std::string> choices;
  int64_t min_size = 0, max_size = 1 << 20;
  // false: a checkpoint may be resumed with another value (thread count, step budget)
  bool identity = true;
};

namespace config_fields {

template <class T>
std::string Format(const T& v) {
  std::ostringstream s;
  s.precision(17);
  if constexpr (std::is_same_v<T, bool>) {
    s << (v ? "true" : "false");
  } else if constexpr (std::is_same_v<T, std::string>) {
    s << '"' << v << '"';
  } else if constexpr (std::is_arithmetic_v<T>) {
    s << v;
  } else {  // a vector of numbers
    s << '[';
    for (size_t i = 0; i < v.size(); ++i) s << (i ? ", " : "") << v[i];
    s << ']';
  }
  return s.str();
}

inline std::string CheckNumber(double x, const FieldSpec& spec) {
  if (!std::isfinite(x)) return "is not a finite number";
  if (x >= spec.lo && x <= spec.hi && !(spec.lo_open && x == spec.lo)) return "";
  constexpr double kUnbounded = std::numeric_limits<double>::max();
  const std::string lo = (spec.lo_open ? "> " : ">= ") + Format(spec.lo);
  if (spec.hi == kUnbounded) return "must be " + lo;
  if (spec.lo == -kUnbounded) return "must be <= " + Format(spec.hi);
  return "must be " + lo + " and <= " + Format(spec.hi);
}

// Why `v` violates `spec`, or "" when it does not.
template <class T>
std::string Violation(const T& v, const FieldSpec& spec) {
  if constexpr (std::is_same_v<T, bool>) {
    return "";
  } else if constexpr (std::is_same_v<T, std::string>) {
    if (spec.choices.empty())
      return static_cast<int64_t>(v.size()) < spec.min_size ? "must not be empty" : "";
    for (const std::string& c : spec.choices)
      if (v == c) return "";
    std::string list;
    for (const std::string& c : spec.choices) list += (list.empty() ? "" : ", ") + c;
    return "must be one of " + list;
  } else if constexpr (std::is_arithmetic_v<T>) {
    return CheckNumber(static_cast<double>(v), spec);
  } else {
    const auto n = static_cast<int64_t>(v.size());
    if (n < spec.min_size || n > spec.max_size) {
      return "has " + std::to_string(n) + " elements, allowed " + std::to_string(spec.min_size) +
             " to " + std::to_string(spec.max_size);
    }
    for (const auto& x : v) {
      const std::string why = CheckNumber(static_cast<double>(x), spec);
      if (!why.empty()) return "has an element " + Format(x) + " that " + why;
    }
    return "";
  }
}

// Calls Field/Section of a visitor with dotted keys below `prefix`.
class Prefix {
 public:
  std::string Key(const char* name) const { return prefix_ + name; }
  template <class Sub, class Self>
  void Enter(const char* name, Sub& sub, Self& self) {
    const std::string saved = prefix_;
    prefix_ += std::string(name) + ".";
    VisitFields(sub, self);
    prefix_ = saved;
  }
  const std::string& prefix() const { return prefix_; }

 private:
  std::string prefix_;
};

class Validator : public Prefix {
 public:
  explicit Validator(std::string context) : context_(std::move(context)) {}
  template <class T>
  void Field(const char* name, const T& v, const FieldSpec& spec) {
    const std::string why = Violation(v, spec);
    if (!why.empty()) throw Error(context_ + ": " + Key(name) + " = " + Format(v) + " " + why);
  }
  template <class Sub>
  void Section(const char* name, Sub& sub) { Enter(name, sub, *this); }

 private:
  std::string context_;
};

class TomlWriter : public Prefix {
 public:
  explicit TomlWriter(bool identity_only) : identity_only_(identity_only) {}
  template <class T>
  void Field(const char* name, const T& v, const FieldSpec& spec) {
    // a scalar after a section would land in that section's TOML table
    APB_CHECK(prefix() == open_table_);
    if (identity_only_ && !spec.identity) return;
    out_ << name << " = " << Format(v) << "\n";
  }
  template <class Sub>
  void Section(const char* name, Sub& sub) {
    out_ << "\n[" << prefix() << name << "]\n";
    open_table_ = prefix() + name + ".";
    Enter(name, sub, *this);
  }
  std::string str() const { return out_.str(); }

 private:
  bool identity_only_;
  std::string open_table_;  // the table the next scalar lands in
  std::ostringstream out_;
};

}  // namespace config_fields

// Throws apb::Error "<context>: <key> = <value> <why>" for the first field outside its spec.
template <class Config>
void ValidateFields(const Config& config, const std::string& context) {
  config_fields::Validator v(context);
  VisitFields(const_cast<Config&>(config), v);  // the validator only reads
}

// The config as a TOML document (after `header`, a comment line), every field of its table;
// identity_only leaves out the fields a resumed run may change.
template <class Config>
std::string ConfigToToml(const Config& config, const std::string& header,
                         bool identity_only = false) {
  config_fields::TomlWriter w(identity_only);
  VisitFields(const_cast<Config&>(config), w);  // the writer only reads
  return "# " + header + "\n" + w.str();
}

}  // namespace apb
