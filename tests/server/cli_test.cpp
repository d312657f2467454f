// The `handlab` executable as a user runs it: exit codes, messages, files left behind.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <filesystem>

#include "test_data.h"

namespace handlab::server {
namespace {

namespace fs = std::filesystem;

struct CliRun {
  int code;
  std::string out, err;
};

std::string quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

CliRun handlab(const std::string& args) {
  test::TempDir io;
  const std::string cmd = quote(HANDLAB_BINARY) + " " + args + " >" + quote((io / "out").string()) +
                          " 2>" + quote((io / "err").string()) + " </dev/null";
  const int status = std::system(cmd.c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, test::read_file(io / "out"),
          test::read_file(io / "err")};
}

const std::string kLong = test::data_path("vectors/pipeline_small/recording.long.csv").string();

TEST(Cli, EveryCommandHasHelp) {
  for (const char* c : {"serve", "joints", "version"}) {
    const CliRun r = handlab(std::string(c) + " --help");
    EXPECT_EQ(r.code, 0) << c;
    EXPECT_NE(r.out.find("usage: handlab " + std::string(c)), std::string::npos) << c;
  }
  const CliRun overview = handlab("--help");
  EXPECT_EQ(overview.code, 0);
  EXPECT_NE(overview.out.find("joints"), std::string::npos);
}

TEST(Cli, UnknownCommandsAndOptionsAreUsageErrors) {
  EXPECT_EQ(handlab("frobnicate").code, 2);
  const CliRun r = handlab("joints " + quote(kLong) + " --filter 5");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("unknown option --filter"), std::string::npos) << r.err;
  EXPECT_EQ(handlab("joints " + quote(kLong) + " --rate fast").code, 2);
  EXPECT_EQ(handlab("serve --port 70000").code, 2);
}

TEST(Cli, JointsWritesTheOutputFileAndReportsWhatItDid) {
  test::TempDir dir;
  const CliRun r =
      handlab("joints " + quote(kLong) + " --filter-hz 5 -o " + quote((dir / "j.csv").string()));
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("4 trials, 160 frames"), std::string::npos) << r.err;
  const std::string out = test::read_file(dir / "j.csv");
  EXPECT_EQ(out.substr(0, out.find('\n')),
            "participant,movement,trial,frame,t,joint,qw,qx,qy,qz,rx,ry,rz,roll,yaw,pitch");
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1 + 160 * 15);
  EXPECT_EQ(std::distance(fs::directory_iterator(dir.path()), fs::directory_iterator()), 1);
}

TEST(Cli, BadInputExitsTwoNamesLineAndFieldAndLeavesNoFile) {
  test::TempDir dir;
  std::string text = test::read_file(kLong);
  // Line 40: corrupt its qz field.
  std::size_t start = 0;
  for (int i = 1; i < 40; ++i) start = text.find('\n', start) + 1;
  const std::size_t end = text.find('\n', start);
  text.replace(text.rfind(',', end) + 1, end - text.rfind(',', end) - 1, "1.2.3");
  test::write_file(dir / "bad.csv", text);
  const fs::path out = dir / "j.csv";
  test::write_file(out, "previous results\n");  // an existing output is not touched either

  const CliRun r =
      handlab("joints " + quote((dir / "bad.csv").string()) + " -o " + quote(out.string()));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("bad.csv:40: field 'qz': not a finite number: '1.2.3'"), std::string::npos)
      << r.err;
  EXPECT_EQ(test::read_file(out), "previous results\n");
  EXPECT_EQ(std::distance(fs::directory_iterator(dir.path()), fs::directory_iterator()), 2);
}

TEST(Cli, TooShortTrialToFilterIsBadInput) {
  test::TempDir dir;
  const std::string text = test::read_file(kLong);
  std::size_t cut = 0;
  for (int i = 0; i < 1 + 16 * 9; ++i) cut = text.find('\n', cut) + 1;  // header + 9 frames
  test::write_file(dir / "short.csv", text.substr(0, cut));
  const CliRun r = handlab("joints " + quote((dir / "short.csv").string()) + " --filter-hz 5");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("has 9 frames; filtering needs more than 9"), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty());  // nothing on standard output either
}

TEST(Cli, MissingInputFileIsBadInput) {
  const CliRun r = handlab("joints /nonexistent/recording.csv");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("/nonexistent/recording.csv: cannot open"), std::string::npos) << r.err;
}

TEST(Cli, BoresightFileErrorsAreBadInput) {
  test::TempDir dir;
  test::write_file(dir / "b.csv", "station,qw,qx,qy,qz\n1,1,0,0,0\n");
  const CliRun r =
      handlab("joints " + quote(kLong) + " --boresight " + quote((dir / "b.csv").string()));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("station 2 is missing"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace handlab::server
