#include "app/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <string>
#include <system_error>

namespace sb::app {

void write_file_atomically(const std::filesystem::path& path, std::string_view text) {
  const std::filesystem::path dir = path.has_parent_path() ? path.parent_path() : ".";
  if (std::error_code ec; std::filesystem::is_directory(path, ec)) {
    throw std::invalid_argument(path.string() +
                                ": is a folder; expected the path of a file to write");
  }
  const std::filesystem::path tmp =
      dir / ("." + path.filename().string() + ".tmp-" + std::to_string(::getpid()));
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) {
    throw std::runtime_error(tmp.string() + ": cannot create the temporary file (" +
                             std::strerror(errno) + ")");
  }
  std::size_t done = 0;
  int failed = 0;  // errno of the first failing call
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      failed = errno;
      break;
    }
    done += static_cast<std::size_t>(n);
  }
  if (failed == 0 && ::fsync(fd) != 0) {
    failed = errno;
  }
  if (::close(fd) != 0 && failed == 0) {
    failed = errno;
  }
  std::error_code ec;
  if (failed != 0) {
    std::filesystem::remove(tmp, ec);
    throw std::runtime_error(tmp.string() + ": write failed (" + std::strerror(failed) + ")");
  }
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    const std::string why = ec.message();  // (before remove() sets ec again)
    std::filesystem::remove(tmp, ec);
    throw std::runtime_error(path.string() +
                             ": cannot rename the temporary file into place: " + why);
  }
  sync_folder(dir);
}

void sync_folder(const std::filesystem::path& dir) {
  // The rename is durable once the folder's entry is on disk (a power cut could otherwise bring
  // back the old entry after the caller removed the files it named). Best effort: a folder that
  // cannot be opened or synced (some file systems refuse) leaves the rename as the kernel has it.
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
}

}  // namespace sb::app
