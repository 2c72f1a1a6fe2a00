// milltwin::config::Reader: the messages every milltwin file shares ("FILE:LINE: key what").
#include <gtest/gtest.h>

#include <limits>

#include "milltwin/config/config.hpp"

namespace config = milltwin::config;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Moved out, not copied: a copied toml++ node forgets its source line.
toml::table parsed(const std::string& text) {
  auto t = config::parse_text("t.toml", text);
  if (!t.ok()) {
    ADD_FAILURE() << t.error();
    return {};
  }
  return std::move(*t);
}

}  // namespace

TEST(ConfigReader, RangesSayTheirBoundsAndTheValue) {
  const toml::table t = parsed("a = -1\nb = inf\nc = 0.005\nd = 0\ne = 2\nf = 1.0\ng = \"x\"\nh = 700\n");
  config::Reader r("t.toml", t);
  EXPECT_FALSE(r.opt_num("a", 0, kInf, true, true));
  EXPECT_FALSE(r.opt_num("b", -kInf, kInf, false, false));
  EXPECT_FALSE(r.opt_zero_or_num("c", 0.01, 10));
  EXPECT_EQ(r.opt_zero_or_num("d", 0.01, 10), 0.0);
  EXPECT_EQ(r.opt_zero_or_num("e", 0.01, 10), 2.0);
  EXPECT_FALSE(r.opt_num("f", 0, 1, false, true));
  EXPECT_FALSE(r.opt_num("g", 0, 1, false, false));
  EXPECT_FALSE(r.opt_integer("h", 0, 256));
  EXPECT_FALSE(r.opt_num("absent", 0, 1, false, false));
  const std::vector<std::string> want = {"t.toml:1: a must be > 0, got -1",
                                         "t.toml:2: b must be a finite number, got inf",
                                         "t.toml:3: c must be 0 or in [0.01, 10], got 0.005",
                                         "t.toml:6: f must be in [0, 1), got 1",
                                         "t.toml:7: g must be a number",
                                         "t.toml:8: h must be in [0, 256], got 700"};
  EXPECT_EQ(r.errors, want);
}

TEST(ConfigReader, UnknownKeysAndTablesAndAValueWhereATableBelongs) {
  const toml::table t = parsed("csv = 5\n[signal]\nrolling_window = 2\nrolling_window_s = 1\n[sourse]\nurl = \"x\"\n"
                               "[store.db]\nx = 1\n");
  config::Reader r("t.toml", t);
  (void)r.opt_num("csv.gap_factor", 1, kInf, true, true);
  (void)r.opt_num("signal.rolling_window_s", 0, kInf, true, true);
  (void)r.opt_str("store.db");  // a table where a string belongs: named once, by the lookup
  r.check_unknown();
  const std::vector<std::string> want = {"t.toml:7: store.db must be a string",
                                         "t.toml:1: csv must be a table ([csv])",
                                         "t.toml:3: signal.rolling_window is an unknown key",
                                         "t.toml:5: sourse is an unknown table"};
  EXPECT_EQ(r.errors, want);
}

TEST(ConfigReader, OriginsNameWhereEachGoodKeyWasSet) {
  toml::table t = parsed("[a]\nb = 1\nc = -1\n");
  auto set = config::apply_overrides(t, {"a.e=3"});
  ASSERT_TRUE(set.ok());
  config::Reader r("t.toml", t, *set);
  EXPECT_EQ(r.opt_num("a.b", 0, 10, false, false), 1.0);
  EXPECT_FALSE(r.opt_num("a.c", 0, 10, false, false));  // refused: where it was set is no origin
  EXPECT_FALSE(r.opt_num("a.d", 0, 10, false, false));  // absent
  EXPECT_EQ(r.opt_num("a.e", 0, 10, false, false), 3.0);
  const std::map<std::string, std::string> want = {{"a.b", "t.toml:2"}, {"a.e", "--set a.e"}};
  EXPECT_EQ(r.origins(), want);
  EXPECT_EQ(r.errors, std::vector<std::string>{"t.toml:3: a.c must be in [0, 10], got -1"});
}
