#pragma once
// Shared harness of nudge's libFuzzer targets (issue 9, item 5; see fuzz/README.md).
//
// Every nudge loader takes a path, so a target writes the fuzzer's bytes into files of a
// per-process scratch folder (/tmp/nudge-fuzz-XXXXXX, created once, reused for every input,
// removed at exit) and calls the loader. The accepted outcomes are a successful load and a
// nudge::Error whose message names a path in that folder (the CLI contract: one `error:` line
// naming the file; the CLI itself folds line breaks into blanks). Everything else is a finding
// and aborts, so that libFuzzer saves the input: another exception type, an error message that
// names no file, a sanitizer report, a crash, or more than -timeout seconds for one input.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace nudge::fuzz {

/// A seed input of a target: file name in the corpus folder and its bytes.
using Seed = std::pair<std::string, std::string>;

// --- Provided by each target --------------------------------------------------------------

/// Small valid inputs. `NUDGE_FUZZ_WRITE_SEEDS=DIR ./fuzz_X` writes them into DIR and exits;
/// fuzz/corpus/<target>/ holds their committed copies.
std::vector<Seed> seeds();

/// One-time set-up before the first input (write the default files of a multi-file format).
void setUp();

// --- Provided by fuzz_support.cpp ---------------------------------------------------------

/// The per-process scratch folder.
const std::filesystem::path& scratchDir();

/// A sub-folder `name` of the scratch folder, emptied (created if needed).
std::filesystem::path freshDir(const std::string& name);

/// Writes `bytes` to `file` (truncating).
void writeFile(const std::filesystem::path& file, std::string_view bytes);

/// The whole file.
std::string readFile(const std::filesystem::path& file);

/// Prints "nudge-fuzz finding (<what>): <detail>" and aborts.
[[noreturn]] void finding(const char* what, const std::string& detail);

/// True when NUDGE_FUZZ_KNOWN (a '|'-separated list of substrings) matches `detail`: a finding
/// already reported, accepted while its fix is pending so that fuzzing can look past it. Never
/// set in CI.
bool isKnownFinding(const std::string& detail);

/// Checks a caught nudge::Error message: non-empty and naming a path in scratchDir().
void checkErrorMessage(const char* what, const char* message);

/// Runs `load()`; accepts success and a well-formed nudge::Error, reports anything else.
/// Returns true when `load()` returned normally.
template <typename F>
bool expectLoadOrError(const char* what, F&& load);

}  // namespace nudge::fuzz

#include "fuzz_support_inl.hpp"
