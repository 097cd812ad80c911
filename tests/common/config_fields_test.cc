// The field-table machinery on a config of its own: validation messages name the dotted key,
// the TOML writer emits sections after scalars and leaves non-identity fields out on request.
#include "common/config_fields.h"

#include <gtest/gtest.h>

#include "common/expect_error.h"

namespace apb {
namespace {

struct Inner {
  double rate = 0.5;
  std::vector<int64_t> widths = {4, 8};
};

template <class V>
void VisitFields(Inner& c, V& v) {
  v.Field("rate", c.rate, {.lo = 0, .hi = 1, .lo_open = true});
  v.Field("widths", c.widths, {.lo = 1, .hi = 64, .min_size = 1, .max_size = 3});
}

struct Outer {
  std::string mode = "a";
  int threads = 2;
  bool flag = true;
  Inner inner;
};

template <class V>
void VisitFields(Outer& c, V& v) {
  v.Field("mode", c.mode, {.choices = {"a", "b"}});
  v.Field("threads", c.threads, {.lo = 0, .hi = 8, .identity = false});
  v.Field("flag", c.flag, {});
  v.Section("inner", c.inner);
}

TEST(ConfigFieldsTest, TomlHasEveryFieldAndTheIdentityLeavesSomeOut) {
  Outer c;
  EXPECT_EQ(ConfigToToml(c, "h"),
            "# h\nmode = \"a\"\nthreads = 2\nflag = true\n\n[inner]\nrate = 0.5\n"
            "widths = [4, 8]\n");
  EXPECT_EQ(ConfigToToml(c, "h", true),
            "# h\nmode = \"a\"\nflag = true\n\n[inner]\nrate = 0.5\nwidths = [4, 8]\n");
}

TEST(ConfigFieldsTest, ViolationsNameTheDottedKeyAndTheRule) {
  Outer c;
  EXPECT_NO_THROW(ValidateFields(c, "ctx"));
  c.inner.rate = 0.0;
  testing::ExpectErrorMentions([&] { ValidateFields(c, "ctx"); },
                               "ctx: inner.rate = 0 must be > 0 and <= 1");
  c.inner.rate = std::nan("");
  testing::ExpectErrorMentions([&] { ValidateFields(c, "ctx"); }, "is not a finite number");
  c.inner.rate = 1.0;
  c.inner.widths = {};
  testing::ExpectErrorMentions([&] { ValidateFields(c, "ctx"); },
                               "inner.widths = [] has 0 elements, allowed 1 to 3");
  c.inner.widths = {4, 100};
  testing::ExpectErrorMentions([&] { ValidateFields(c, "ctx"); }, "has an element 100");
  c.inner.widths = {4};
  c.mode = "c";
  testing::ExpectErrorMentions([&] { ValidateFields(c, "ctx"); },
                               "mode = \"c\" must be one of a, b");
  c.mode = "b";
  c.threads = 9;
  testing::ExpectErrorMentions([&] { ValidateFields(c, "ctx"); }, "threads = 9 must be");
}

}  // namespace
}  // namespace apb
