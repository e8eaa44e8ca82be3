// The bad-input catalogue of docs/RELIABILITY.md: every row of its table is run against the
// built binary, which must exit with the row's code and print the row's message. The table
// is the test, so the documentation cannot drift from what the commands do.
#include <gtest/gtest.h>

#include <fstream>
#include <regex>

#include "tests/infer/cli.h"
#include "tests/reliability/fixtures.h"

namespace occ::testing {
namespace {

namespace fs = std::filesystem;

struct Row {
  std::string id, command, message;
  int exit = 0;
};

std::string unquote(std::string s) {
  s = std::regex_replace(s, std::regex(R"(^\s+|\s+$)"), "");
  if (s.size() >= 2 && s.front() == '`' && s.back() == '`') s = s.substr(1, s.size() - 2);
  return s;
}

std::vector<Row> catalogue() {
  const char* src = std::getenv("OCCFLOW_SOURCE_DIR");
  const fs::path root =
      src ? fs::path(src) : fs::path(__FILE__).parent_path().parent_path().parent_path();
  const fs::path doc = root / "docs" / "RELIABILITY.md";
  std::ifstream in(doc);
  if (!in) throw std::runtime_error(doc.string() + ": cannot open the catalogue");
  std::vector<Row> rows;
  std::string line;
  bool inside = false;
  while (std::getline(in, line)) {
    if (line.rfind("<!-- catalogue:bad-input", 0) == 0) inside = true;
    if (line.rfind("<!-- /catalogue", 0) == 0) inside = false;
    if (!inside || line.rfind("| ", 0) != 0 || line.rfind("| # ", 0) == 0) continue;
    std::vector<std::string> cells;
    size_t p = 1;
    for (size_t c; (c = line.find(" | ", p)) != std::string::npos; p = c + 2)
      cells.push_back(line.substr(p, c - p));
    cells.push_back(line.substr(p, line.rfind(" |") - p));
    if (cells.size() != 5)
      throw std::runtime_error("catalogue row with " + std::to_string(cells.size()) +
                               " cells: " + line);
    rows.push_back({unquote(cells[0]), unquote(cells[2]), unquote(cells[4]), std::stoi(cells[3])});
  }
  return rows;
}

std::string with_fixtures(std::string s, const fs::path& F) {
  for (size_t p; (p = s.find("$F")) != std::string::npos;) s.replace(p, 2, F.string());
  return s;
}

TEST(BadInputCatalogue, EveryRowExitsWithItsCodeAndMessage) {
  const std::vector<Row> rows = catalogue();
  ASSERT_GE(rows.size(), 50u) << "the catalogue table was not found or lost rows";
  const fs::path& F = reliability_fixtures();
  for (const Row& r : rows) {
    SCOPED_TRACE(r.id + ": " + r.command);
    const CliResult res = run_occflow(with_fixtures(r.command, F), F);
    EXPECT_EQ(res.code, r.exit) << res.out;
    EXPECT_NE(res.out.find(with_fixtures(r.message, F)), std::string::npos)
        << "expected the message: " << with_fixtures(r.message, F) << "\ngot:\n"
        << res.out;
    // Never a crash, an abort or CLI11's own exit codes.
    EXPECT_EQ(res.out.find("terminate called"), std::string::npos) << res.out;
  }
}

}  // namespace
}  // namespace occ::testing

namespace occ::testing {
namespace {

// The last line of a failed run: its error message.
std::string error_line(const std::string& out) {
  std::string s = out;
  while (!s.empty() && s.back() == '\n') s.pop_back();
  return s.substr(s.rfind('\n') == std::string::npos ? 0 : s.rfind('\n') + 1);
}

TEST(BadInputCatalogue, AFlagAndTheSameValueInJsonGetTheSameAnswer) {
  // These flags once fell back to the config's value for 0 or negative values (exit 0)
  // while the JSON refused them.
  const fs::path& F = reliability_fixtures();
  const std::pair<const char*, const char*> flags[] = {
      {"--batch", "batch"},
      {"--seed", "seed"},
      {"--val-interval", "val_interval"},
      {"--checkpoint-interval", "checkpoint_interval"},
      {"--loader-threads", "loader_threads"}};
  for (const auto& [flag, key] : flags) {
    for (const char* v : {"0", "-1", "-5", "3", "300", "4294967297"}) {
      SCOPED_TRACE(fmt::format("{} {} / {}={}", flag, v, key, v));
      const std::string base =
          fmt::format("train --config {} --print-config ", q(F / "train.json"));
      const CliResult a = run_occflow(base + fmt::format("{} {}", flag, v), F);
      const CliResult b = run_occflow(base + fmt::format("--set {}={}", key, v), F);
      EXPECT_EQ(a.code, b.code) << a.out << "\n---\n" << b.out;
      if (a.code != 0) {
        EXPECT_EQ(error_line(a.out), error_line(b.out));
      } else {
        EXPECT_EQ(a.out, b.out);  // the same resolved config
      }
    }
  }
}

}  // namespace
}  // namespace occ::testing
