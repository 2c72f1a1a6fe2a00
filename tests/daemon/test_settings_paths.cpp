// Relative paths in a milltwind config file resolve against the file's folder, not the
// working directory (systemd starts the daemon in /var/lib/milltwin).
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "milltwin/daemon/settings.hpp"

namespace fs = std::filesystem;

namespace {

// Runs the body with the working directory set to `dir`, then restores it.
template <class F>
void in_dir(const fs::path& dir, F&& body) {
  const fs::path old = fs::current_path();
  fs::current_path(dir);
  body();
  fs::current_path(old);
}

}  // namespace

TEST(DaemonSettingsPaths, ShippedConfigValidatesFromAnotherWorkingDirectory) {
  const fs::path cfg = fs::path(MILLTWIN_SOURCE_DIR) / "configs" / "milltwind.toml";
  const fs::path elsewhere = fs::temp_directory_path();
  in_dir(elsewhere, [&] {
    std::vector<std::string> errors;
    auto s = milltwin::daemon::load_daemon_settings(cfg.string(), {}, errors);
    milltwin::daemon::validate(s, errors);
    EXPECT_TRUE(errors.empty()) << (errors.empty() ? "" : errors.front());
    EXPECT_EQ(fs::path(s.twin.config),
              (cfg.parent_path() / "mills" / "attritor-responsive-400rpm.toml").lexically_normal());
    EXPECT_TRUE(fs::exists(s.twin.config));
  });
}

TEST(DaemonSettingsPaths, FileValuesResolveNextToTheFileFlagsAndAbsolutePathsDoNot) {
  const fs::path dir = fs::temp_directory_path() / ("milltwin-paths-" + std::to_string(::getpid()));
  fs::create_directories(dir / "etc" / "mills");
  fs::copy_file(fs::path(MILLTWIN_SOURCE_DIR) / "configs" / "mills" / "attritor-responsive-400rpm.toml",
                dir / "etc" / "mills" / "r.toml", fs::copy_options::overwrite_existing);
  std::ofstream(dir / "etc" / "a.toml") << "[store]\ndb = \"state/live.db\"\n[twin]\nconfig = \"mills/r.toml\"\n";
  std::ofstream(dir / "etc" / "b.toml") << "[store]\ndb = \"/var/lib/milltwin/x.db\"\n";
  fs::create_directories(dir / "cwd");
  in_dir(dir / "cwd", [&] {
    std::vector<std::string> errors;
    auto a = milltwin::daemon::load_daemon_settings((dir / "etc" / "a.toml").string(), {}, errors);
    milltwin::daemon::validate(a, errors);
    EXPECT_TRUE(errors.empty()) << (errors.empty() ? "" : errors.front());
    EXPECT_EQ(fs::path(a.pipeline.store.db), dir / "etc" / "state" / "live.db");
    EXPECT_EQ(fs::path(a.twin.config), dir / "etc" / "mills" / "r.toml");

    auto b = milltwin::daemon::load_daemon_settings((dir / "etc" / "b.toml").string(), {}, errors);
    EXPECT_EQ(b.pipeline.store.db, "/var/lib/milltwin/x.db");
    // a default the file does not set stays relative to the working directory
    EXPECT_EQ(b.twin.config, milltwin::daemon::DaemonSettings{}.twin.config);
  });
  // a relative path given to the loader itself (no folder) keeps working
  in_dir(dir / "etc", [&] {
    std::vector<std::string> errors;
    auto a = milltwin::daemon::load_daemon_settings("a.toml", {}, errors);
    milltwin::daemon::validate(a, errors);
    EXPECT_TRUE(errors.empty()) << (errors.empty() ? "" : errors.front());
    EXPECT_EQ(a.twin.config, "mills/r.toml");
  });
  fs::remove_all(dir);
}
