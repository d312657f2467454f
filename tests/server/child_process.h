#pragma once
// The handlab binary as a child process for a test's scope: its first line of standard output
// (a path, a port, a cue), a signal to end it, and its exit status. Always reaped.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <stdexcept>
#include <string>
#include <vector>

namespace handlab::test {

class ChildProcess {
 public:
  // Runs `handlab ARGS...` (the build's, or the executable `binary`) and waits for its first
  // line of standard output.
  explicit ChildProcess(std::vector<std::string> args, std::string binary = HANDLAB_BINARY) {
    int out[2];
    if (pipe(out) != 0) throw std::runtime_error("pipe");
    pid_ = fork();
    if (pid_ < 0) throw std::runtime_error("fork");
    if (pid_ == 0) {
      dup2(out[1], 1);
      close(out[0]);
      std::vector<char*> argv{binary.data()};
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      execv(binary.c_str(), argv.data());
      _exit(127);
    }
    close(out[1]);
    char ch;
    while (read(out[0], &ch, 1) == 1 && ch != '\n') first_line_ += ch;
    close(out[0]);
  }
  ~ChildProcess() { stop(SIGKILL); }
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  const std::string& first_line() const { return first_line_; }
  pid_t pid() const { return pid_; }

  // Sends `sig` and reaps the child; its exit code, or -signal when a signal ended it.
  int stop(int sig = SIGTERM) {
    if (pid_ <= 0) return status_;
    kill(pid_, sig);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = 0;
    status_ = WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
    return status_;
  }

 private:
  pid_t pid_ = 0;
  int status_ = -1;
  std::string first_line_;
};

// The port of `handlab serve`'s first line ("listening on http://ADDR:PORT (database …)").
inline int port_of(const std::string& line) {
  const auto colon = line.rfind(':', line.find(" (database"));
  return std::stoi(line.substr(colon + 1));
}

}  // namespace handlab::test
