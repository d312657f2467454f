#pragma once
// `handlab emulate` as a child process for a test's scope: its pty path, always stopped.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <string>
#include <vector>

namespace handlab::test {

class EmulatorProcess {
 public:
  explicit EmulatorProcess(std::vector<std::string> args) {
    int out[2];
    if (pipe(out) != 0) throw std::runtime_error("pipe");
    pid_ = fork();
    if (pid_ == 0) {
      dup2(out[1], 1);
      close(out[0]);
      std::vector<char*> argv{const_cast<char*>(HANDLAB_BINARY), const_cast<char*>("emulate")};
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      execv(HANDLAB_BINARY, argv.data());
      _exit(127);
    }
    close(out[1]);
    char ch;
    while (read(out[0], &ch, 1) == 1 && ch != '\n') path_ += ch;
    close(out[0]);
  }
  ~EmulatorProcess() { stop(); }
  EmulatorProcess(const EmulatorProcess&) = delete;
  EmulatorProcess& operator=(const EmulatorProcess&) = delete;

  const std::string& path() const { return path_; }
  // SIGTERM and the exit status (0 when it stopped cleanly).
  int stop() {
    if (pid_ <= 0) return status_;
    kill(pid_, SIGTERM);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = 0;
    status_ = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return status_;
  }

 private:
  pid_t pid_ = 0;
  int status_ = -1;
  std::string path_;
};

}  // namespace handlab::test
