// Writing output files so that a reader never sees a partial file: the content goes to a
// temporary file in the destination's folder, is flushed to disk, and replaces the
// destination by rename() only when complete. An earlier file at the destination is left
// intact by any failure.
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace cml::io {

// Throws cml::Error when path cannot be written: empty, a directory, in a folder that does
// not exist or is not writable, or the same file as one of inputs (see CheckNotAnInput).
// Commands call it before any work.
void CheckOutputPath(const std::string& path, const std::vector<std::string>& inputs = {});

// Throws cml::Error when output is the same file as one of inputs, whatever the spelling:
// "./log.csv", a symbolic link or a hard link to it count (same device and inode). Inputs
// or an output that do not exist are skipped: there is nothing to lose.
void CheckNotAnInput(const std::string& output, const std::vector<std::string>& inputs);

// A file written in pieces and published by Commit(). Destroyed without Commit(), it
// removes its temporary file and leaves the destination as it was. Not copyable.
class AtomicFile {
 public:
  // Creates the temporary file "<folder>/.<name>.tmp-XXXXXX". Throws cml::Error.
  explicit AtomicFile(std::string path);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  // Appends data (buffered). Throws cml::Error on a write error (disk full, file size limit).
  void Write(std::string_view data);
  // Flushes, fsyncs, closes and renames over the destination. Throws cml::Error.
  void Commit();

  const std::string& path() const { return path_; }
  const std::string& temp_path() const { return temp_path_; }

 private:
  void Flush();
  void Discard();

  std::string path_;
  std::string temp_path_;
  std::string buffer_;
  int fd_ = -1;
  bool committed_ = false;
};

// Writes content to path atomically. Throws cml::Error.
void WriteFileAtomically(const std::string& path, std::string_view content);

// Files published together: written into a hidden staging folder inside the destination
// folder and moved into place by Commit(), one rename per file, once every file is
// complete. Destroyed without Commit(), it removes the staging folder and leaves the
// destination as it was, so a command that fails part way loses no earlier result and
// publishes none of its own. Not copyable.
class StagedFolder {
 public:
  // Creates "<folder>/.cml-staging-XXXXXX"; folder must exist. Throws cml::Error.
  explicit StagedFolder(std::string folder);
  ~StagedFolder();
  StagedFolder(const StagedFolder&) = delete;
  StagedFolder& operator=(const StagedFolder&) = delete;

  // Where to write the files.
  const std::string& path() const { return staging_; }
  // Moves every staged file into the folder, replacing files of the same name, then
  // removes the files named in `replaced` that this run did not write (an earlier run's
  // results that would otherwise sit beside the new ones). Throws cml::Error.
  void Commit(const std::vector<std::string>& replaced = {});

 private:
  std::string folder_;
  std::string staging_;
  bool committed_ = false;
};

}  // namespace cml::io
