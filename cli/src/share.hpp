// Where the files milltwin ships live (the sample bursts, the mill and experiment
// configs): found at run time, so the same binary works in the build tree and installed.
#pragma once

#include <filesystem>
#include <vector>

namespace milltwin::cli {

// Candidate data folders (each holding bursts/), in the order they are tried:
// $MILLTWIN_DATA_DIR; <binary>/../share/milltwin/data (an install under any prefix);
// <binary>/../../data (a build folder inside the source tree: build/bin/milltwin);
// the configured install's share folder (CMAKE_INSTALL_FULL_DATADIR/milltwin/data).
std::vector<std::filesystem::path> data_dir_candidates();

// The first candidate that has a bursts/ folder; empty when none has.
std::filesystem::path find_data_dir();

}  // namespace milltwin::cli
