// The one rule for outputs (src/io/output_path.h), held against the ways a hostile but realistic user, or
// a second process, once made a command destroy an input or leave a file behind (issue 43: defects 1-7,
// 13-15 and 18 at the level of the rule; tests/python/test_outputs.py runs the commands themselves).
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "flow4d/error.h"
#include "formats/zip.h"
#include "io/output_path.h"
#include "io/temporaries.h"
#include "tests/error_of.h"
#include "tests/scratch_dir.h"

namespace flow4d {
namespace {

namespace fs = std::filesystem;
using test::error_of;

void write_text(const std::string& path, const std::string& text) { std::ofstream(path) << text; }
std::string read_text(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), {});
}
size_t entries_in(const fs::path& dir) { return size_t(std::distance(fs::directory_iterator(dir), {})); }

TEST(OutputsTest, AnInputIsRefusedThroughEverySpellingAndLinkEvenWithForce) {
  test::ScratchDir dir("outputs_inputs");
  const std::string in = dir / "w.safetensors";
  write_text(in, "weights");
  fs::create_symlink(in, dir / "link.safetensors");
  fs::create_hard_link(in, dir / "hard.safetensors");
  fs::create_directory(dir / "sweeps");
  write_text(dir / "sweeps/000.bin", "sweep");
  const io::Inputs inputs{in, dir / "sweeps"};
  for (const std::string& out : {in, dir / "link.safetensors", dir / "hard.safetensors",
                                 (dir.path() / "." / "w.safetensors").string(), dir / "sweeps/000.bin"}) {
    const std::string e = error_of([&] { io::check_output_path(out, true, inputs); });
    EXPECT_NE(e.find("is the input"), std::string::npos) << out << ": " << e;
  }
  EXPECT_EQ(read_text(in), "weights");
  EXPECT_NO_THROW(io::check_output_path(dir / "new.h5", false, inputs));
  EXPECT_NO_THROW(io::check_output_path(in + ".x", false, io::Inputs{dir / "missing"}))
      << "a missing input is skipped: its reader reports it";
}

TEST(OutputsTest, AnExistingOutputNeedsForceAndTwoOutputsMayNotBeOneFile) {
  test::ScratchDir dir("outputs_force");
  write_text(dir / "out.csv", "old");
  EXPECT_NE(error_of([&] { io::check_output_path(dir / "out.csv", false); }).find("pass --force"), std::string::npos);
  EXPECT_NO_THROW(io::check_output_path(dir / "out.csv", true));
  EXPECT_NE(error_of([&] {
              io::check_distinct_outputs({dir / "a.h5", dir / "b.csv", dir / "./a.h5"});
            }).find("same file"),
            std::string::npos);
  EXPECT_NO_THROW(io::check_distinct_outputs({dir / "a.h5", "", dir / "b.csv"}));
}

TEST(OutputsTest, AnUnwritableDirectoryIsFoundBeforeAnyWork) {
  // /proc takes no new file, for root neither (access(2) would have said yes to root on a read-only mount).
  const std::string e = error_of([] { io::check_output_path("/proc/flow4d_output_test.h5", false); });
  EXPECT_NE(e.find("cannot create a file in '/proc'"), std::string::npos) << e;
}

TEST(OutputsTest, ATemporaryNeverFollowsASymlinkPlantedUnderThePredictableName) {
  test::ScratchDir dir("outputs_planted");
  const std::string out = dir / "out.h5", victim = dir / "victim.txt";
  write_text(victim, "precious");
  fs::create_symlink(victim, out + ".partial." + std::to_string(::getpid()));  // the name once used
  io::write_file_atomically(out, "flow", io::Existing::refuse);
  EXPECT_EQ(read_text(victim), "precious");
  EXPECT_FALSE(fs::is_symlink(out));
  EXPECT_EQ(read_text(out), "flow");
}

TEST(OutputsTest, AFileThatAppearedMeanwhileIsNotReplacedWithoutForce) {
  test::ScratchDir dir("outputs_race");
  const std::string out = dir / "same.h5";
  io::check_output_path(out, false);  // both processes pass the check: the file is not there yet
  io::AtomicFile mine(out, io::Existing::refuse);
  mine.write("mine", 4);
  write_text(out, "theirs");  // the other process publishes first
  const std::string e = error_of([&] { mine.commit(); });
  EXPECT_NE(e.find("appeared while this command ran"), std::string::npos) << e;
  EXPECT_EQ(read_text(out), "theirs");
  EXPECT_EQ(entries_in(dir.path()), 1u) << "no temporary is left";
}

TEST(OutputsTest, ReplacingKeepsThePermissionsAndWritesThroughASymlink) {
  test::ScratchDir dir("outputs_mode");
  const std::string real = dir / "log.h5", link = dir / "link.h5";
  write_text(real, "old");
  ::chmod(real.c_str(), 0400);
  fs::create_symlink(real, link);
  io::write_file_atomically(link, "new", io::Existing::replace);
  EXPECT_TRUE(fs::is_symlink(link)) << "the link stays a link";
  EXPECT_EQ(read_text(real), "new") << "the file it names gets the content";
  struct stat st {};
  ASSERT_EQ(::stat(real.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 07777, 0400u);
}

TEST(OutputsTest, TemporariesOfDeadProcessesAreRemovedAndThoseOfLiveOnesKept) {
  test::ScratchDir dir("outputs_stale");
  const std::string out = dir / "flow.h5";
  const pid_t child = ::fork();
  if (child == 0) ::_exit(0);
  ::waitpid(child, nullptr, 0);                      // a pid that is gone now
  const std::string live = io::temporary_name(out);  // <out>.partial.<pid>.<8 hex>.<host>
  const std::string host = live.substr((out + ".partial." + std::to_string(::getpid()) + ".").size() + 9);
  const std::string dead = out + ".partial." + std::to_string(child) + ".0000abcd." + host;
  const std::string elsewhere = out + ".partial." + std::to_string(child) + ".0000abcd.another-host";
  write_text(dead, "left by a killed run");
  fs::create_directory(dead + "-dir");  // not a temporary's name: kept
  fs::create_directory(out + ".partial." + std::to_string(child) + ".0000abce." + host);  // a staging directory
  write_text(elsewhere, "a pid of another machine says nothing here");
  write_text(live, "ours, still running");
  io::write_file_atomically(out, "flow", io::Existing::refuse);
  EXPECT_FALSE(fs::exists(dead)) << "a dead process's temporary is removed";
  EXPECT_FALSE(fs::exists(out + ".partial." + std::to_string(child) + ".0000abce." + host));
  EXPECT_TRUE(fs::exists(live)) << "a live process's temporary is kept";
  EXPECT_TRUE(fs::exists(elsewhere));
  EXPECT_TRUE(fs::exists(dead + "-dir"));
}

TEST(OutputsTest, ATempDirIsPublishedWholeOrRemoved) {
  test::ScratchDir dir("outputs_tempdir");
  const std::string out = dir / "npy";
  {
    io::TempDir t(out);
    write_text(t.path() + "/a.npy", "a");
  }  // destroyed unpublished: an interrupted run
  EXPECT_EQ(entries_in(dir.path()), 0u);
  {
    io::TempDir t(out);
    write_text(t.path() + "/a.npy", "a");
    t.publish(io::Existing::refuse);
  }
  EXPECT_EQ(read_text(out + "/a.npy"), "a");
  io::TempDir again(out);
  EXPECT_NE(error_of([&] { again.publish(io::Existing::refuse); }).find("appeared"), std::string::npos);
  write_text(again.path() + "/b.npy", "b");
  again.publish(io::Existing::replace);
  EXPECT_TRUE(fs::exists(out + "/b.npy"));
  EXPECT_FALSE(fs::exists(out + "/a.npy"));
  EXPECT_EQ(entries_in(dir.path()), 1u);
}

TEST(OutputsTest, NamesFromDataStayOnePathComponent) {
  for (const std::string& bad : std::vector<std::string>{"", ".", "..", "a/b", "..\\x", "a\nb", "\xff\xfe", "/abs"}) {
    const std::string e = error_of([&] { io::check_path_component(bad, "log id"); });
    EXPECT_NE(e.find("log id"), std::string::npos) << "'" << bad << "': " << e;
  }
  for (const std::string& good :
       std::vector<std::string>{"0b1e0f33-2a4f-3a4e-9f4b-a6b0e0c5f2a1", "315969629019741000", "...h5x", "Ünïcode"})
    EXPECT_NO_THROW(io::check_path_component(good, "log id")) << good;
}

TEST(OutputsTest, ZipEntriesCannotEscapeAndNonAsciiNamesAreMarkedUtf8) {
  test::ScratchDir dir("outputs_zip");
  write_text(dir / "f", "data");
  for (const std::string bad : {"../1.feather", "./1.feather", "a//b", "/abs", "a/../b", "a\\b"}) {
    const std::string e = error_of([&] { io::write_zip(dir / "bad.zip", {{bad, dir / "f"}}, io::Existing::refuse); });
    EXPECT_NE(e.find("zip entry"), std::string::npos) << bad << ": " << e;
    EXPECT_FALSE(fs::exists(dir / "bad.zip"));
  }
  io::write_zip(dir / "ok.zip", {{"Ünï/1.feather", dir / "f"}, {"ascii/2.feather", dir / "f"}}, io::Existing::refuse);
  const std::string z = read_text(dir / "ok.zip");
  auto flags_at = [&](size_t header) { return uint16_t(uint8_t(z[header + 6]) | uint8_t(z[header + 7]) << 8); };
  const size_t first = z.find("PK\x03\x04"), second = z.find("PK\x03\x04", first + 4);
  ASSERT_NE(second, std::string::npos);
  EXPECT_EQ(flags_at(first) & 0x0800, 0x0800) << "bit 11: the name is UTF-8";
  EXPECT_EQ(flags_at(second) & 0x0800, 0) << "an ASCII name needs no flag";
}

}  // namespace
}  // namespace flow4d
