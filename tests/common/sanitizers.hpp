// Cases too slow under AddressSanitizer/UndefinedBehaviorSanitizer (10-30x slower) run in the
// Release build of the same test command only; the sanitizer build still runs the shorter
// cases of the same code paths. One definition for every test file.
#pragma once

#include <gtest/gtest.h>

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define MILLTWIN_UNDER_SANITIZERS 1
#else
#define MILLTWIN_UNDER_SANITIZERS 0
#endif

// Skips the current test under the sanitizers, saying why; a no-op in other builds.
#if MILLTWIN_UNDER_SANITIZERS
#define MILLTWIN_SKIP_UNDER_SANITIZERS(why) GTEST_SKIP() << "run in the Release build only (too slow under the sanitizers): " << (why)
#else
#define MILLTWIN_SKIP_UNDER_SANITIZERS(why) (void)0
#endif
