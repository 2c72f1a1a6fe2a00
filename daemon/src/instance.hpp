// One writer per database: an exclusive lock on the database file itself (its inode,
// whatever name reaches it), and the identity (device, inode) of the database file, to
// notice it being deleted or replaced.
#pragma once

#include <sys/types.h>

#include <string>

namespace milltwin::daemon {

// Holds an exclusive flock on the database file (created empty when new) while alive,
// and notes its pid in `<real path of db>.lock`. A second milltwind on the same file,
// by any path, gets std::runtime_error naming the holder's pid; a file with more than
// one hard link, or not a regular file, is refused. Must outlive the Store.
class InstanceLock {
 public:
  explicit InstanceLock(const std::string& db_path);
  ~InstanceLock();
  InstanceLock(const InstanceLock&) = delete;
  InstanceLock& operator=(const InstanceLock&) = delete;
  const std::string& note_path() const { return path_; }  // the pid note

 private:
  std::string path_;
  int fd_ = -1;
};

// The database file as opened; check() says what happened to it since, or "".
class FileIdentity {
 public:
  FileIdentity() = default;
  explicit FileIdentity(const std::string& path);
  std::string check() const;  // "" when the path still names the same file

 private:
  std::string path_;
  dev_t dev_ = 0;
  ino_t ino_ = 0;
};

}  // namespace milltwin::daemon
