#include <gtest/gtest.h>
#include <handlab/api/io/csv.h>

#include <sstream>

namespace handlab::api::io {
namespace {

TEST(Csv, LineReaderHandlesCrlfBomLongLinesAndAMissingFinalNewline) {
  const std::string long_field(5000, 'x');
  std::istringstream in("\xEF\xBB\xBFh1,h2\r\na,b\n\n" + long_field + "\nlast");
  LineReader r(in, 16);  // tiny blocks: lines straddle block boundaries and outgrow the buffer
  std::string_view line;
  std::vector<std::string> got;
  while (r.next(line)) got.emplace_back(line);
  EXPECT_EQ(got, (std::vector<std::string>{"h1,h2", "a,b", "", long_field, "last"}));
  EXPECT_EQ(r.line_number(), 5u);
}

TEST(Csv, SplitTrimsSpacesAndQuotes) {
  std::vector<std::string_view> f;
  split(" a ,\"P01\",,3", f);
  ASSERT_EQ(f.size(), 4u);
  EXPECT_EQ(f[0], "a");
  EXPECT_EQ(f[1], "P01");
  EXPECT_EQ(f[2], "");
  EXPECT_EQ(f[3], "3");
}

TEST(Csv, NumbersMustBeWholeAndFinite) {
  EXPECT_EQ(parse_double("0.25"), 0.25);
  EXPECT_EQ(parse_double("+1e-3"), 1e-3);
  EXPECT_EQ(parse_double("-0.5"), -0.5);
  for (const char* bad : {"", "abc", "1.0x", "nan", "inf", "-inf", "1,0", " "})
    EXPECT_FALSE(parse_double(bad).has_value()) << bad;
  EXPECT_EQ(parse_int("16"), 16);
  EXPECT_EQ(parse_int("+3"), 3);
  for (const char* bad : {"", "1.5", "x", "99999999999999999999"})
    EXPECT_FALSE(parse_int(bad).has_value()) << bad;
}

TEST(Csv, AppendFixedRoundsAndTrims) {
  const auto fmt = [](double x, int d) {
    std::string s;
    append_fixed(s, x, d);
    return s;
  };
  EXPECT_EQ(fmt(0.0, 10), "0");
  EXPECT_EQ(fmt(-1e-15, 10), "0");
  EXPECT_EQ(fmt(0.25, 10), "0.25");
  EXPECT_EQ(fmt(-3.0, 10), "-3");
  EXPECT_EQ(fmt(179.99999999996, 10), "180");
  EXPECT_EQ(fmt(0.123456789012345, 10), "0.123456789");
  EXPECT_EQ(fmt(-0.00000000005, 10), "-0.0000000001");  // half away from zero
  EXPECT_EQ(fmt(2.5e7, 3), "25000000");                 // beyond the fast path
  // Round trip within half a unit of the last place.
  for (double x : {0.9493822295123, -0.0012199235456, 89.99999999, 1e-11}) {
    const std::string s = fmt(x, 10);
    EXPECT_NEAR(*parse_double(s), x, 0.5e-10 + 1e-16) << s;
  }
}

}  // namespace
}  // namespace handlab::api::io
