// Running the programs as a user does, for the CLI tests: the exit code and
// everything printed, and a scratch folder per test.
#pragma once

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <unistd.h>

namespace traverse::testing_cli {

struct CliRun {
    int code = -1;          // exit code; -1 when killed by a signal
    std::string output;     // stdout and stderr
};

// Runs `program args` through the shell (args are quoted by the caller).
inline CliRun run_program(const std::string& program, const std::string& args, const std::string& env = "") {
    const std::string cmd = (env.empty() ? "" : env + " ") + program + " " + args + " 2>&1";
    CliRun r;
    FILE* p = popen(cmd.c_str(), "r");
    if (!p) return r;
    char buf[4096];
    size_t n;
    while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.output.append(buf, n);
    const int status = pclose(p);
    r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return r;
}

#ifdef TRAVERSE_BINARY
// The traverse program under test, and make_truth beside it (tools/).
inline const std::string kTraverse = TRAVERSE_BINARY;
inline const std::string kMakeTruth =
    (std::filesystem::path(TRAVERSE_BINARY).parent_path().parent_path() / "tools" / "make_truth").string();

// Runs `traverse args`.
inline CliRun run_traverse(const std::string& args) { return run_program(kTraverse, args); }
#endif

// Runs a whole command line.
inline CliRun run_command(const std::string& cmd) { return run_program(cmd, ""); }

inline nlohmann::json read_json(const std::filesystem::path& p) {
    std::ifstream f(p);
    return nlohmann::json::parse(f);
}

inline std::string slurp(const std::filesystem::path& p) {
    std::ifstream f(p, std::ios::binary);
    std::stringstream ss;
    ss << f.rdbuf();
    return ss.str();
}

// A fresh folder named after the running test, removed afterwards.
class ScratchDir {
public:
    explicit ScratchDir(const std::string& prefix) {
        dir_ = std::filesystem::temp_directory_path() /
               (prefix + "_" + std::to_string(::getpid()) + "_" +
                ::testing::UnitTest::GetInstance()->current_test_info()->name());
        std::filesystem::remove_all(dir_);
        std::filesystem::create_directories(dir_);
    }
    ~ScratchDir() { std::filesystem::remove_all(dir_); }
    std::string p(const std::string& name) const { return (dir_ / name).string(); }
    void write(const std::string& name, const std::string& text) const { std::ofstream(dir_ / name) << text; }
    const std::filesystem::path& path() const { return dir_; }

private:
    std::filesystem::path dir_;
};

}  // namespace traverse::testing_cli
