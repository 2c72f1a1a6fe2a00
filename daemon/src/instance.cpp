#include "instance.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <stdexcept>

namespace milltwin::daemon {

namespace {

// The pid note's path: beside the file the path resolves to, so every symlink to the
// database finds the same note.
std::string pid_note_path(const std::string& db_path) {
  char* real = ::realpath(db_path.c_str(), nullptr);
  std::string p = real ? std::string(real) : db_path;
  std::free(real);
  return p + ".lock";
}

}  // namespace

// The lock is on the database file itself (its inode), not on a name: a symlink or a
// second path to the same file finds it taken. flock() locks are apart from the POSIX
// record locks SQLite takes on the same file (Linux), and the descriptor stays open as
// long as the store: closing it would drop this process's POSIX locks on the file.
InstanceLock::InstanceLock(const std::string& db_path) : path_(pid_note_path(db_path)) {
  if (db_path == ":memory:") return;  // a private database: no file to share
  fd_ = ::open(db_path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);  // SQLite takes an empty file as a new database
  if (fd_ < 0) throw std::runtime_error(db_path + ": cannot open the database file: " + std::strerror(errno));
  struct stat st {};
  if (::fstat(fd_, &st) != 0) {
    const int e = errno;
    ::close(fd_);
    fd_ = -1;
    throw std::runtime_error(db_path + ": cannot stat the database file: " + std::strerror(e));
  }
  if (!S_ISREG(st.st_mode) || st.st_nlink > 1) {
    ::close(fd_);
    fd_ = -1;
    if (!S_ISREG(st.st_mode)) throw std::runtime_error(db_path + ": not a regular file (store.db must name a database file)");
    throw std::runtime_error(db_path + ": the database file has " + std::to_string(st.st_nlink) +
                             " hard links; SQLite keeps its -wal and -journal files by name, so a writer through "
                             "another name would use a journal of its own and can corrupt the database: refusing it "
                             "(remove the other links: find / -samefile " + db_path + ")");
  }
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int e = errno;
    ::close(fd_);
    fd_ = -1;
    std::string holder = "?";
    if (FILE* f = std::fopen(path_.c_str(), "r")) {
      char buf[32] = {};
      if (std::fgets(buf, sizeof buf, f)) holder = buf;
      std::fclose(f);
      while (!holder.empty() && (holder.back() == '\n' || holder.back() == ' ')) holder.pop_back();
    }
    if (e == EWOULDBLOCK)
      throw std::runtime_error(db_path + ": another milltwind (pid " + holder + ", noted in " + path_ +
                               ") is writing this database (it holds the lock on the file itself, whatever the name "
                               "it was given); refusing to start a second writer");
    throw std::runtime_error(db_path + ": cannot lock the database file: " + std::strerror(e));
  }
  // The holder's pid, for the message above (a note only: the lock is the flock).
  if (FILE* f = std::fopen(path_.c_str(), "w")) {
    std::fprintf(f, "%d\n", static_cast<int>(::getpid()));
    std::fclose(f);
  }
}

InstanceLock::~InstanceLock() {
  if (fd_ >= 0) ::close(fd_);  // releases the lock; the note stays (removing it would race a new holder)
}

FileIdentity::FileIdentity(const std::string& path) : path_(path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0) {
    dev_ = st.st_dev;
    ino_ = st.st_ino;
  }
}

std::string FileIdentity::check() const {
  if (path_.empty()) return {};
  struct stat st {};
  if (::stat(path_.c_str(), &st) != 0)
    return errno == ENOENT ? "deleted" : std::string("cannot be checked: ") + std::strerror(errno);
  if (st.st_dev != dev_ || st.st_ino != ino_) return "replaced by another file";
  return {};
}

}  // namespace milltwin::daemon
