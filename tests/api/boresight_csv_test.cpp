#include <gtest/gtest.h>
#include <handlab/api/errors.h>
#include <handlab/api/io/boresight_csv.h>

#include <sstream>

namespace handlab::api::io {
namespace {

std::string boresight_text(int skip = 0) {
  std::string s = "station,qw,qx,qy,qz\n";
  for (int st = 16; st >= 1; --st)  // any order
    if (st != skip) s += std::to_string(st) + ",0,0,0.6,0.8\n";
  return s;
}

analysis::Boresight read_boresight(const std::string& text) {
  std::istringstream in(text);
  return read_boresight_csv(in, "b.csv");
}

InputError boresight_error(const std::string& text) {
  try {
    read_boresight(text);
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << "no InputError";
  return InputError("", 0, "", "");
}

TEST(BoresightCsv, ReadsSixteenStationsInAnyOrder) {
  const auto b = read_boresight(boresight_text());
  for (const auto& q : b) EXPECT_EQ(q, analysis::Quat(0, 0, 0.6, 0.8));
}

TEST(BoresightCsv, ErrorsNameLineAndField) {
  EXPECT_EQ(boresight_error(boresight_text(7)).field(), "station");
  EXPECT_NE(boresight_error(boresight_text(7)).message().find("station 7 is missing"),
            std::string::npos);
  EXPECT_EQ(boresight_error("station,qw,qx,qy\n").line(), 1u);
  const InputError dup = boresight_error(boresight_text() + "3,1,0,0,0\n");
  EXPECT_EQ(dup.line(), 18u);
  EXPECT_NE(dup.message().find("already given on line 15"), std::string::npos) << dup.what();
  std::string bad = boresight_text();
  bad.replace(bad.find("0.8"), 3, "0.9");  // line 2: norm ≈ 1.08
  EXPECT_EQ(boresight_error(bad).line(), 2u);
  EXPECT_EQ(boresight_error(bad).field(), "qw");
  bad = boresight_text();
  bad.replace(bad.find("0.6"), 3, "x");
  EXPECT_EQ(boresight_error(bad).field(), "qy");
}

}  // namespace
}  // namespace handlab::api::io
