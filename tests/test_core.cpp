// core/: the pieces every layer uses to read hostile input and write safely —
// UTF-8 and quoting, the file-name gate, JSON without trust, process locks,
// atomic and write-through files.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>

#include "core/atomic_file.hpp"
#include "core/file_name.hpp"
#include "core/json_fields.hpp"
#include "core/module.hpp"
#include "core/process_lock.hpp"
#include "core/read_file.hpp"
#include "core/sha256.hpp"
#include "core/shared_library.hpp"
#include "core/text.hpp"
#include "core/text_lines.hpp"
#include "tests/support.hpp"

using namespace calbench;
namespace fs = std::filesystem;

TEST(Text, Utf8IsCheckedByteByByte) {
  EXPECT_FALSE(core::first_invalid_utf8("plain ASCII, ü, €, 𝄞"));
  EXPECT_EQ(core::first_invalid_utf8("ab\xff"), 2u);
  EXPECT_EQ(core::first_invalid_utf8("\xc0\xaf"), 0u);          // overlong '/'
  EXPECT_EQ(core::first_invalid_utf8("x\xed\xa0\x80"), 1u);     // a UTF-16 surrogate
  EXPECT_EQ(core::first_invalid_utf8("\xf4\x90\x80\x80"), 0u);  // past U+10FFFF
  EXPECT_EQ(core::first_invalid_utf8("\xe2\x82"), 0u);          // cut short
  auto e = core::check_utf8_file("a: 1\nb: \"x\xfey\"\n", "p.yaml");
  ASSERT_FALSE(e);
  EXPECT_EQ(e.error().message, "p.yaml:2: not UTF-8 text (byte 0xFE at column 6); save the file as UTF-8");
}

TEST(Text, QuotesAtMostEightyCharacters) {
  EXPECT_EQ(core::quote("abc"), "'abc'");
  EXPECT_EQ(core::quote("a\nb\x01\xff"), "'a\\nb\\x01\\xFF'");
  const std::string big(1 << 20, 'x');
  EXPECT_EQ(core::quote(big), "'" + std::string(80, 'x') + "'… (1048576 bytes)");
  EXPECT_EQ(core::clip(big, 3), "xxx… (1048576 bytes)");
  EXPECT_EQ(core::quote("üüü", 2), "'üü'… (6 bytes)");  // never cut inside a character
}

TEST(FileName, AFolderAsTypedIsNamedByItsLastPart) {
  EXPECT_EQ(core::folder_path("s1/"), "s1");
  EXPECT_EQ(core::folder_path("./a//b/"), "a/b");
  EXPECT_EQ(core::folder_path("/tmp/s1"), "/tmp/s1");
  EXPECT_EQ(core::folder_path("/"), "/");
  EXPECT_EQ(core::folder_path("sessions/s1/").filename(), "s1");
}

TEST(FileName, OneGateForEveryNameThatBecomesAFile) {
  for (const char* ok : {"SIM0001", "node-7_b", "x_up", "N&'1 ü", "piecewise5"})
    EXPECT_EQ(core::file_name_problem(ok), "") << ok;
  EXPECT_EQ(core::file_name_problem("../x"), "it contains '/'");
  EXPECT_EQ(core::file_name_problem("/etc/passwd"), "it contains '/'");
  EXPECT_EQ(core::file_name_problem(".."), "it starts with '.'");
  EXPECT_EQ(core::file_name_problem(".hidden"), "it starts with '.'");
  EXPECT_EQ(core::file_name_problem("-rf"), "it starts with '-'");
  EXPECT_EQ(core::file_name_problem(std::string("a\0b", 3)), "it contains a NUL byte");
  EXPECT_EQ(core::file_name_problem("a\tb"), "it contains the control character 0x09");
  EXPECT_EQ(core::file_name_problem(std::string(300, 'n')), "it is 300 bytes long (at most 100)");
  EXPECT_EQ(core::file_name_problem("a\xff"), "it is not UTF-8 text");
  EXPECT_EQ(core::file_name_problem("a:b"), "it contains ':'");
  EXPECT_EQ(core::file_name_problem("trail."), "it ends with '.' or a space");
  EXPECT_EQ(core::file_name_problem(""), "it is empty");
  auto e = core::check_file_name("../../x", "--serial");
  ASSERT_FALSE(e);
  EXPECT_EQ(e.error().message, "--serial '../../x' cannot be a file name: it contains '/'");
}

TEST(Json, HostileTextIsAnErrorNeverAThrow) {
  auto big = core::parse_json("{\n \"schema\": 1e400\n}", "c.json");
  ASSERT_FALSE(big);
  EXPECT_EQ(big.error().message, "c.json:2: the number '1e400' is beyond the range of a double");
  auto deep = core::parse_json(std::string(100000, '[') + std::string(100000, ']'), "d.json");
  ASSERT_FALSE(deep);
  EXPECT_EQ(deep.error().message, "d.json:1: JSON nested more than 64 levels deep; this is not a file calbench wrote");
  // Brackets inside strings do not count.
  EXPECT_TRUE(core::parse_json("{\"a\": \"" + std::string(1000, '[') + "\"}", "s.json"));
  auto utf8 = core::parse_json("{\"a\": \"\xff\"}", "u.json");
  ASSERT_FALSE(utf8);
  EXPECT_EQ(utf8.error().message.rfind("u.json:1: not valid JSON (byte ", 0), 0u) << utf8.error().message;
  auto cut = core::parse_json("{\"a\": [1, 2", "cut.json");
  ASSERT_FALSE(cut);
  EXPECT_NE(cut.error().message.find("the file is damaged or cut short"), std::string::npos);
  EXPECT_EQ(core::dump_json(nlohmann::json("a\xff")), "\"a\xef\xbf\xbd\"");
}

TEST(Json, FieldsNameTheirPath) {
  const auto j = nlohmann::json::parse(R"({"bench": {"seed": -1, "name": 5}, "n": 2.5})");
  auto r = core::read_json_fields("m.json", ErrorKind::integrity, [&](const core::JsonFields& f) {
    return f.unsigned_integer(f.at(f.at(j, "bench", ""), "seed", "bench."), "bench.seed");
  });
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message, "m.json: field 'bench.seed' must be a whole number from 0 to 18446744073709551615");
  auto missing = core::read_json_fields("m.json", ErrorKind::integrity, [&](const core::JsonFields& f) {
    return f.string(f.at(j, "procedure", ""), "procedure");
  });
  EXPECT_EQ(missing.error().message, "m.json: missing field 'procedure'");
  auto range = core::read_json_fields("m.json", ErrorKind::integrity,
                                      [&](const core::JsonFields& f) { return f.integer(j["n"], "n", 1, 64); });
  EXPECT_EQ(range.error().message, "m.json: field 'n' must be a whole number from 1 to 64");
}

TEST(ProcessLock, OneHolderNamedToTheNextAndFreedWhenItDies) {
  test::TempDir tmp;
  const auto path = tmp.path() / "x.lock";
  // A child process takes the lock and is then killed with -9.
  int ready[2];
  ASSERT_EQ(::pipe(ready), 0);
  const pid_t child = ::fork();
  if (child == 0) {
    auto l = core::ProcessLock::acquire(path, "session s1/");
    const char c = l ? 'y' : 'n';
    [[maybe_unused]] auto w = ::write(ready[1], &c, 1);
    ::pause();
    ::_exit(0);
  }
  char c = 0;
  ASSERT_EQ(::read(ready[0], &c, 1), 1);
  ASSERT_EQ(c, 'y');
  auto second = core::ProcessLock::acquire(path, "session s1/");
  ASSERT_FALSE(second);
  EXPECT_EQ(second.error().kind, ErrorKind::bench);
  const std::string m = second.error().message;
  EXPECT_EQ(m.rfind(fmt::format("session s1/ is in use by another calbench (pid {} host ", child), 0), 0u) << m;
  EXPECT_NE(m.find(" since 20"), std::string::npos) << m;
  EXPECT_NE(m.find("; wait for it to end, or stop it"), std::string::npos) << m;
  ::kill(child, SIGKILL);
  ::waitpid(child, nullptr, 0);
  // The kernel dropped the dead holder's lock.
  auto after = core::ProcessLock::acquire(path, "session s1/");
  ASSERT_TRUE(after) << after.error().message;
  EXPECT_EQ(test::read_file(path).rfind(fmt::format("pid {} ", ::getpid()), 0), 0u);
  ::close(ready[0]);
  ::close(ready[1]);
}

TEST(AtomicFile, DevicesAndFifosAreWrittenThroughNeverReplaced) {
  test::TempDir tmp;
  ASSERT_TRUE(core::write_file_atomically("/dev/null", "nothing\n"));
  struct stat st {};
  ASSERT_EQ(::stat("/dev/null", &st), 0);
  EXPECT_TRUE(S_ISCHR(st.st_mode)) << "/dev/null must stay a character device";
  // A symlink to a device: the same.
  fs::create_symlink("/dev/null", tmp.path() / "null-link");
  ASSERT_TRUE(core::write_file_atomically(tmp.path() / "null-link", "x"));
  EXPECT_TRUE(fs::is_symlink(tmp.path() / "null-link"));
  // A FIFO gets the bytes.
  const auto fifo = tmp.path() / "fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const pid_t reader = ::fork();
  if (reader == 0) {
    const std::string got = test::read_file(fifo);
    ::_exit(got == "through the fifo\n" ? 0 : 1);
  }
  ASSERT_TRUE(core::write_file_atomically(fifo, "through the fifo\n"));
  int status = 0;
  ::waitpid(reader, &status, 0);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  EXPECT_TRUE(fs::is_fifo(fifo));
  // A symlink to a regular file keeps the link and replaces the file it names.
  test::write_file(tmp.path() / "real.txt", "old");
  fs::create_symlink(tmp.path() / "real.txt", tmp.path() / "link.txt");
  ASSERT_TRUE(core::write_file_atomically(tmp.path() / "link.txt", "new"));
  EXPECT_TRUE(fs::is_symlink(tmp.path() / "link.txt"));
  EXPECT_EQ(test::read_file(tmp.path() / "real.txt"), "new");
  // A folder is refused by name.
  auto dir = core::write_file_atomically(tmp.path(), "x");
  ASSERT_FALSE(dir);
  EXPECT_EQ(dir.error().message, fmt::format("cannot write {}: it is a folder", tmp.path().string()));
}

TEST(AtomicFile, AnUncommittedWriterLeavesTheTargetAndNoTemporaryFile) {
  test::TempDir tmp;
  const auto target = tmp.path() / "big.csv";
  test::write_file(target, "old\n");
  {
    auto w = core::AtomicFileWriter::open(target);
    ASSERT_TRUE(w);
    for (int i = 0; i < 100000; ++i) ASSERT_TRUE(w->write("0123456789012345678901234567890123456789\n"));
  }  // destroyed without commit: an error on the way
  EXPECT_EQ(test::read_file(target), "old\n");
  EXPECT_EQ(core::remove_atomic_temp_files(tmp.path()), 0u);
  auto w = core::AtomicFileWriter::open(target);
  ASSERT_TRUE(w);
  ASSERT_TRUE(w->write("new\n"));
  ASSERT_TRUE(w->commit());
  EXPECT_EQ(test::read_file(target), "new\n");
}

TEST(AtomicFile, LeftoverTemporaryFilesAreRecognisedAndRemoved) {
  test::TempDir tmp;
  fs::create_directories(tmp.path() / "captures" / "x_up");
  test::write_file(tmp.path() / "captures" / "x_up" / ".SIM0003.csv.Ab12Cd", "half");
  test::write_file(tmp.path() / ".calbench.lock", "pid 1");
  test::write_file(tmp.path() / ".SIM0001.journal", "frames");
  EXPECT_TRUE(core::is_atomic_temp_file(".SIM0003.csv.Ab12Cd"));
  EXPECT_FALSE(core::is_atomic_temp_file(".calbench.lock"));
  EXPECT_FALSE(core::is_atomic_temp_file(".SIM0001.journal"));
  EXPECT_EQ(core::remove_atomic_temp_files(tmp.path()), 1u);
  EXPECT_TRUE(fs::exists(tmp.path() / ".calbench.lock"));
  EXPECT_TRUE(fs::exists(tmp.path() / ".SIM0001.journal"));
}

TEST(ReadTextFile, SizeIsBoundedSoNoFileExhaustsMemory) {
  auto zero = core::read_text_file("/dev/zero", 1 << 20);
  ASSERT_FALSE(zero);
  EXPECT_EQ(zero.error().message, "/dev/zero is larger than 1 MiB; this is not a file calbench reads");
}

// Lines of a file read in blocks: cut by a block's end, longer than a
// block, the last one without a newline; the same lines as from memory, the
// SHA-256 of the whole file, the size bounded.
TEST(TextLines, FileBlocksGiveTheLinesMemoryGives) {
  test::TempDir dir;
  std::string text;
  for (int i = 0; text.size() < 3 * core::FileLines::kBlockBytes; ++i) text += fmt::format("line {},{}\r\n", i, i * i);
  text += std::string(core::FileLines::kBlockBytes + 17, 'x') + "\n\n";  // longer than a block, then an empty line
  text += "last, no newline";
  const auto path = dir.path() / "lines.csv";
  test::write_file(path, text);
  auto file = core::FileLines::open(path, text.size(), core::FileLines::Digest::sha256);
  ASSERT_TRUE(file) << file.error().message;
  EXPECT_EQ(file->size_bytes(), text.size());
  core::MemoryLines memory(text);
  std::size_t n = 0;
  while (auto want = memory.next()) {
    const auto got = file->next();
    ASSERT_TRUE(got) << "line " << memory.line_number();
    ASSERT_EQ(*got, *want) << "line " << memory.line_number();
    ASSERT_EQ(file->line_number(), memory.line_number());
    ++n;
  }
  EXPECT_FALSE(file->next());
  EXPECT_FALSE(file->error());
  EXPECT_EQ(memory.consumed_bytes(), text.size());
  EXPECT_EQ(file->consumed_bytes(), text.size());
  EXPECT_EQ(file->sha256_hex(), core::sha256_hex(text));
  EXPECT_GT(n, core::FileLines::kBlockBytes / 10);  // many lines cut by blocks

  auto small = core::FileLines::open(path, 1 << 20);
  ASSERT_FALSE(small);
  EXPECT_EQ(small.error().message, path.string() + " is larger than 1 MiB; this is not a file calbench reads");
  auto folder = core::FileLines::open(dir.path(), 1 << 20);
  ASSERT_FALSE(folder);
  EXPECT_EQ(folder.error().message, dir.path().string() + " is a folder, not a file");
  // A device has no size to refuse it by: it is stopped as it is read.
  auto zero = core::FileLines::open("/dev/zero", 1 << 20);
  ASSERT_TRUE(zero);
  EXPECT_FALSE(zero->next());
  ASSERT_TRUE(zero->error());
  EXPECT_EQ(zero->error()->message, "/dev/zero is larger than 1 MiB; this is not a file calbench reads");
}

// A system library opened when first needed (the store's SQLite and libpq) that is not there, or lacks a
// function, is named with the package that brings it.
TEST(SharedLibrary, AMissingLibraryOrFunctionIsNamedWithItsPackage) {
  auto none = core::SharedLibrary::open("libcalbench-nowhere.so.7", "the test", "libcalbench-nowhere7");
  ASSERT_FALSE(none);
  EXPECT_EQ(none.error().message.rfind("the test needs libcalbench-nowhere.so.7, which cannot be loaded: ", 0), 0u)
      << none.error().message;
  EXPECT_NE(none.error().message.find("; on Debian: apt-get install libcalbench-nowhere7"), std::string::npos)
      << none.error().message;
  auto libc = core::SharedLibrary::open("libc.so.6", "the test", "libc6");
  ASSERT_TRUE(libc) << libc.error().message;
  int (*puts_fn)(const char*) = nullptr;
  void (*nothing)() = nullptr;
  libc->bind("puts", puts_fn);
  EXPECT_NE(puts_fn, nullptr);
  EXPECT_TRUE(libc->complete());
  libc->bind("calbench_no_such_function", nothing);
  libc->bind("calbench_nor_this", nothing);
  auto incomplete = libc->complete();
  ASSERT_FALSE(incomplete);
  EXPECT_EQ(incomplete.error().message,
            "the libc.so.6 loaded lacks calbench_no_such_function, calbench_nor_this; install Debian's libc6");
}

// Where a module is looked for: CALBENCH_MODULE_DIR alone when it is set, else beside the binary and in the build.
TEST(Module, LookedForWhereTheEnvironmentSaysOrBesideTheBinaryThenInTheBuild) {
  ::setenv("CALBENCH_MODULE_DIR", "/opt/elsewhere", 1);
  EXPECT_EQ(core::module_paths("full"), std::vector<std::filesystem::path>{"/opt/elsewhere/libcalbench_full.so"});
  ::unsetenv("CALBENCH_MODULE_DIR");
  const auto paths = core::module_paths("full");
  ASSERT_EQ(paths.size(), 2u);
  EXPECT_EQ(paths[0].filename(), "libcalbench_full.so");
  EXPECT_EQ(paths[0].parent_path().filename(), "calbench");
  EXPECT_EQ(paths[0].parent_path().parent_path().filename(), "libexec");
  EXPECT_EQ(paths[1].parent_path().filename(), "modules");
}
