// prepare_lavapipe_width (engine/runtime/lavapipe_width.h), seen through `occflow devices` in
// a child process (the width is fixed once a process has loaded the driver): 512 bits on an
// AVX-512 CPU with Mesa 22's lavapipe, with a shader cache of its own; the driver's default
// for a newer lavapipe; the environment's width kept, a user's shader cache folder left
// alone, and the demo at the driver's width.
#include "engine/runtime/lavapipe_width.h"

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "tests/common/occflow_binary.h"

namespace occ {
namespace {

namespace fs = std::filesystem;

struct Devices {
  int code = -1;
  std::string out;
};

// `occflow ARGS` (default `devices`) on the suite's lavapipe (OCCFLOW_LVP_ICD, whatever
// driver the caller's environment names), with LP_NATIVE_VECTOR_WIDTH and Mesa's cache
// variables unset, then `env` (NAME=value ..., which may name another ICD file), occflow's
// cache in `cache`; its output in cache/run.log.
Devices devices(const fs::path& cache, const std::string& env,
                const std::string& args = "devices") {
  const fs::path log = cache / "run.log";
  const std::string cmd = fmt::format(
      "env -u LP_NATIVE_VECTOR_WIDTH -u MESA_SHADER_CACHE_DIR -u MESA_GLSL_CACHE_DIR "
      "-u VK_DRIVER_FILES VK_ICD_FILENAMES='{}' OCCFLOW_CACHE_DIR='{}' {} '{}' {} > '{}' 2>&1",
      OCCFLOW_LVP_ICD, cache.string(), env, testing::occflow_binary(), args, log.string());
  const int st = std::system(cmd.c_str());
  std::ifstream in(log);
  std::stringstream ss;
  ss << in.rdbuf();
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, ss.str()};
}

fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / fmt::format("occflow-lpw-{}-{}", name, getpid());
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

bool on_lavapipe(const std::string& out) {
  return out.find("selected: llvmpipe") != std::string::npos;
}

// The Vulkan header version (api_version's patch) the suite's lavapipe ICD file declares:
// 230 for Debian 12's Mesa 22.3, 305 for -DOCCFLOW_LVP_ICD=$(scripts/mesa25.sh).
int suite_icd_header() {
  std::ifstream in(OCCFLOW_LVP_ICD);
  const std::string api = nlohmann::json::parse(in)["ICD"]["api_version"].get<std::string>();
  return std::stoi(api.substr(api.rfind('.') + 1));
}

TEST(LavapipeWidth, Avx512HostsGet512BitsAndAShaderCacheOfTheirOwn) {
  ASSERT_GE(suite_icd_header(), 0) << OCCFLOW_LVP_ICD;
  const fs::path dir = fresh_dir("auto");
  const Devices d = devices(dir, "");
  ASSERT_EQ(d.code, 0) << d.out;
  ASSERT_TRUE(on_lavapipe(d.out)) << "lavapipe (" << OCCFLOW_LVP_ICD << ") was not selected:\n"
                                  << d.out;
  if (__builtin_cpu_supports("avx512f") && suite_icd_header() > 230) {
    // A suite run on a newer lavapipe (Mesa 25): occflow leaves it at its default.
    EXPECT_NE(d.out.find("lavapipe vector width: 256 bits (the driver's default: this lavapipe"),
              std::string::npos)
        << d.out;
    EXPECT_FALSE(fs::exists(dir / "mesa-lavapipe-512"));
  } else if (__builtin_cpu_supports("avx512f")) {
    EXPECT_NE(d.out.find("selected: llvmpipe (LLVM"), std::string::npos) << d.out;
    EXPECT_NE(d.out.find("512 bits) (0;"), std::string::npos) << d.out;
    EXPECT_NE(d.out.find("lavapipe vector width: 512 bits (occflow's choice"), std::string::npos)
        << d.out;
    EXPECT_NE(d.out.find((dir / "mesa-lavapipe-512").string()), std::string::npos) << d.out;
    EXPECT_TRUE(fs::is_directory(dir / "mesa-lavapipe-512"));
  } else {
    EXPECT_NE(d.out.find("lavapipe vector width: 256 bits (the driver's default)"),
              std::string::npos)
        << d.out;
    EXPECT_FALSE(fs::exists(dir / "mesa-lavapipe-512"));
  }
  fs::remove_all(dir);
}

TEST(LavapipeWidth, TheEnvironmentsWidthIsKept) {
  const fs::path dir = fresh_dir("env");
  const Devices d = devices(dir, "LP_NATIVE_VECTOR_WIDTH=256");
  ASSERT_EQ(d.code, 0) << d.out;
  ASSERT_TRUE(on_lavapipe(d.out)) << "lavapipe (" << OCCFLOW_LVP_ICD << ") was not selected:\n"
                                  << d.out;
  EXPECT_NE(d.out.find("256 bits) (0;"), std::string::npos) << d.out;
  EXPECT_NE(d.out.find("lavapipe vector width: 256 bits (LP_NATIVE_VECTOR_WIDTH)\n"),
            std::string::npos)
      << d.out;
  EXPECT_FALSE(fs::exists(dir / "mesa-lavapipe-256"));
  // A width of the user's other than 256 gets its own cache folder too (Mesa's keys do not
  // tell widths apart).
  const Devices w = devices(dir, "LP_NATIVE_VECTOR_WIDTH=512");
  ASSERT_EQ(w.code, 0) << w.out;
  EXPECT_NE(w.out.find("512 bits) (0;"), std::string::npos) << w.out;
  EXPECT_NE(w.out.find("(LP_NATIVE_VECTOR_WIDTH); Mesa shader cache"), std::string::npos) << w.out;
  EXPECT_TRUE(fs::is_directory(dir / "mesa-lavapipe-512"));
  fs::remove_all(dir);
}

TEST(LavapipeWidth, AUsersShaderCacheFolderIsLeftAlone) {
  const fs::path dir = fresh_dir("user-cache");
  const Devices d =
      devices(dir, fmt::format("LP_NATIVE_VECTOR_WIDTH=512 MESA_SHADER_CACHE_DIR='{}'",
                               (dir / "mine").string()));
  ASSERT_EQ(d.code, 0) << d.out;
  ASSERT_TRUE(on_lavapipe(d.out)) << "lavapipe (" << OCCFLOW_LVP_ICD << ") was not selected:\n"
                                  << d.out;
  EXPECT_NE(d.out.find("lavapipe vector width: 512 bits (LP_NATIVE_VECTOR_WIDTH)\n"),
            std::string::npos)
      << d.out;
  EXPECT_FALSE(fs::exists(dir / "mesa-lavapipe-512"));
  fs::remove_all(dir);
}

// A lavapipe newer than the one measured (Mesa 25.0.7 runs the step 1.7x slower at 512
// bits) keeps its default: an ICD file of the suite's lavapipe library that declares Mesa
// 25's Vulkan header.
TEST(LavapipeWidth, ANewerLavapipeKeepsItsDefault) {
  std::ifstream in(OCCFLOW_LVP_ICD);
  ASSERT_TRUE(in) << "no lavapipe ICD file at " << OCCFLOW_LVP_ICD;
  nlohmann::json j = nlohmann::json::parse(in);
  ASSERT_NE(j["ICD"]["library_path"].get<std::string>().find("vulkan_lvp"), std::string::npos)
      << OCCFLOW_LVP_ICD << " is not lavapipe's";
  const fs::path dir = fresh_dir("newer");
  j["ICD"]["api_version"] = "1.4.305";
  std::ofstream(dir / "lvp_icd.json") << j.dump();
  const Devices d =
      devices(dir, fmt::format("VK_ICD_FILENAMES='{}'", (dir / "lvp_icd.json").string()));
  ASSERT_EQ(d.code, 0) << d.out;
  ASSERT_TRUE(on_lavapipe(d.out)) << d.out;
  if (__builtin_cpu_supports("avx512f"))
    EXPECT_NE(d.out.find("lavapipe vector width: 256 bits (the driver's default: this lavapipe "
                         "(Vulkan header 305 in its ICD file) is newer than Mesa 22's"),
              std::string::npos)
        << d.out;
  else
    EXPECT_NE(d.out.find("lavapipe vector width: 256 bits (the driver's default)"),
              std::string::npos)
        << d.out;
  EXPECT_NE(d.out.find("256 bits) (0;"), std::string::npos) << d.out;
  EXPECT_FALSE(fs::exists(dir / "mesa-lavapipe-512"));
  fs::remove_all(dir);
}

// The ICD files read: lavapipe's only, the highest header version, unreadable files skipped.
TEST(LavapipeWidth, ReadsTheHeaderVersionOfLavapipesIcdFiles) {
  const fs::path dir = fresh_dir("icd");
  auto icd = [&](const std::string& name, const std::string& lib, const std::string& api) {
    std::ofstream(dir / name) << nlohmann::json{
        {"file_format_version", "1.0.0"},
        {"ICD",
         {{"library_path", lib},
          {"api_version", api}}}}.dump();
  };
  const char* old = std::getenv("VK_DRIVER_FILES");
  const std::string saved = old ? old : "";
  setenv("VK_DRIVER_FILES", dir.c_str(), 1);
  EXPECT_EQ(lavapipe_icd_header_version(), -1);  // an empty folder
  icd("lvp.json", "/usr/lib/libvulkan_lvp.so", "1.1.230");
  icd("other.json", "/usr/lib/libvk_swiftshader.so", "1.3.999");
  std::ofstream(dir / "broken.json") << "{\"ICD\": ";
  std::ofstream(dir / "notes.txt") << "not an ICD";
  EXPECT_EQ(lavapipe_icd_header_version(), 230);
  icd("lvp25.json", "/opt/mesa25/libvulkan_lvp.so", "1.4.305");
  EXPECT_EQ(lavapipe_icd_header_version(), 305);
  // A list of files, ':'-separated: only those.
  setenv("VK_DRIVER_FILES",
         fmt::format("{}:{}", (dir / "other.json").string(), (dir / "lvp.json").string()).c_str(),
         1);
  EXPECT_EQ(lavapipe_icd_header_version(), 230);
  if (old)
    setenv("VK_DRIVER_FILES", saved.c_str(), 1);
  else
    unsetenv("VK_DRIVER_FILES");
  fs::remove_all(dir);
}

// The demo keeps the driver's width on every host: README's figure was measured there, and
// the 16-lane kernels at 512 bits lead its training elsewhere (docs/BENCH.md). One step of
// it, on a tiny set (its device line names the width).
TEST(LavapipeWidth, TheDemoKeepsTheDriversWidth) {
  const fs::path dir = fresh_dir("demo");
  const Devices d =
      devices(dir, "",
              fmt::format("demo --out '{}' --train-pairs 4 --val-pairs 1 --steps 1 --quiet",
                          (dir / "demo").string()));
  ASSERT_EQ(d.code, 0) << d.out;
  EXPECT_NE(d.out.find("occflow: device llvmpipe (LLVM"), std::string::npos) << d.out;
  EXPECT_NE(d.out.find("256 bits) (cpu)"), std::string::npos) << d.out;
  EXPECT_EQ(d.out.find("512 bits"), std::string::npos) << d.out;
  EXPECT_FALSE(fs::exists(dir / "mesa-lavapipe-512"));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace occ
