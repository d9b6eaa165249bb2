// cml-mpi: `cml fit` on Open MPI, for logs too many or too large for one process. Every rank
// reads its share of the logs (log i on rank i mod P) into one log's statistics each; rank 0
// merges them in the order of the logs, with the pairwise update of SufficientStatistics::Merge
// (Chan, Golub, LeVeque), and fits and writes the model. The statistics travel as version 2
// statistics files (a JSON header line and little-endian doubles, checked on arrival).
//
// Why not MPI_Reduce with MPI_SUM: centred moments do not add (the merge needs the
// difference of the means), and raw sums that would add lose the digits the centring keeps.
// Why in the order of the logs: `cml fit --data` on the same logs merges the same per-log
// statistics in the same order, so the model is the same bit for bit whatever the number of
// ranks (docs/scale.md).
//
// Every failure is collective: a log that fails to read on one rank stops every rank with
// the same message, naming the log, and no model is written.
#include <mpi.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <climits>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <new>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "cli_util.h"
#include "cml/error.h"
#include "cml/io/atomic_file.h"
#include "cml/io/statistics_file.h"
#include "commands.h"
#include "fit_command.h"

namespace cml::mpi {
namespace {

using cli::FitCommandOptions;

// Message tags of the statistics of one log sent to rank 0.
constexpr int kSizeTag = 1, kBytesTag = 2, kReadTag = 3;
// Bytes per MPI message at most (the count is an int).
constexpr std::uint64_t kChunk = 1U << 30;

// The same string on every rank: root's.
std::string Broadcast(std::string text, int root) {
  std::uint64_t size = text.size();
  MPI_Bcast(&size, 1, MPI_UINT64_T, root, MPI_COMM_WORLD);
  text.resize(size);
  for (std::uint64_t at = 0; at < size; at += kChunk) {
    MPI_Bcast(text.data() + at, static_cast<int>(std::min(kChunk, size - at)), MPI_BYTE, root,
              MPI_COMM_WORLD);
  }
  return text;
}

// Every rank throws root's error, if it has one ("" none).
void Agree(const std::string& error, int root) {
  const std::string shared = Broadcast(error, root);
  if (!shared.empty()) throw Error(shared);
}

void SendBytes(const std::string& bytes, int to) {
  const std::uint64_t size = bytes.size();
  MPI_Send(&size, 1, MPI_UINT64_T, to, kSizeTag, MPI_COMM_WORLD);
  for (std::uint64_t at = 0; at < size; at += kChunk) {
    MPI_Send(bytes.data() + at, static_cast<int>(std::min(kChunk, size - at)), MPI_BYTE, to,
             kBytesTag, MPI_COMM_WORLD);
  }
}

std::string ReceiveBytes(int from) {
  std::uint64_t size = 0;
  MPI_Recv(&size, 1, MPI_UINT64_T, from, kSizeTag, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
  std::string bytes(size, '\0');
  for (std::uint64_t at = 0; at < size; at += kChunk) {
    MPI_Recv(bytes.data() + at, static_cast<int>(std::min(kChunk, size - at)), MPI_BYTE, from,
             kBytesTag, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
  }
  return bytes;
}

// What reading one log found and took: rows, transitions, episodes, read, features, gram.
constexpr int kReadFields = 6;
std::vector<double> ReadFields(const io::LogStatistics& s) {
  return {static_cast<double>(s.read.rows),
          static_cast<double>(s.read.transitions),
          static_cast<double>(s.read.episodes),
          s.timing.read,
          s.timing.features,
          s.timing.gram};
}
void AddReadFields(cli::ReadTotals& totals, const std::vector<double>& f) {
  totals.read.rows += static_cast<long>(f[0]);
  totals.read.transitions += static_cast<long>(f[1]);
  totals.read.episodes += static_cast<long>(f[2]);
  totals.timing.read += f[3];
  totals.timing.features += f[4];
  totals.timing.gram += f[5];
}

void RunFit(FitCommandOptions o, int rank, int ranks) {
  const auto start = std::chrono::steady_clock::now();
  // The flags and the logs, checked on rank 0 (the glob expanded there) and shared.
  std::string error;
  std::string logs_text;
  if (rank == 0) {
    try {
      cli::CheckFlagsOfMethod(o);
      if (o.method == cli::kLwprMethod || o.grow) {
        throw Error(std::string(o.grow ? "--grow" : "--method lwpr") +
                    ": cml-mpi fits from statistics (--method lasso or ridge, no --grow); "
                    "run cml fit on one log instead");
      }
      if (o.data.empty()) throw Error("--data: expected logs to fit, got none");
      if (o.spec.state.empty()) throw Error("--state: expected the state columns of --data");
      o.data = cli::ExpandLogs(o.data);
      io::CheckOutputPath(o.out, o.data);
      if (!o.save_stats.empty()) {
        if (o.save_stats == o.out) throw Error("--save-stats: expected a file other than --out");
        io::CheckOutputPath(o.save_stats, o.data);
      }
      cli::FitOptionsOf(o, o.spec.action.size());
      for (const std::string& log : o.data) logs_text += log + '\n';
    } catch (const Error& e) {
      error = e.what();
    }
  }
  Agree(error, 0);
  const std::string text = Broadcast(logs_text, 0);
  o.data.clear();
  for (std::size_t at = 0, end = 0; (end = text.find('\n', at)) != std::string::npos;
       at = end + 1) {
    o.data.push_back(text.substr(at, end - at));
  }
  const FitOptions options = cli::FitOptionsOf(o, o.spec.action.size());
  const int n = static_cast<int>(o.data.size());

  // Round by round, every rank reads one log (log round * P + rank); rank 0 merges the
  // round's statistics in the order of the logs.
  io::StatisticsFile merged;
  cli::ReadTotals totals;
  totals.label = n == 1 ? o.data.front() : cli::Plural(n, "log");
  std::string merge_error;  // rank 0's, told to every rank once every message is received
  for (int round = 0; round * ranks < n; ++round) {
    const int mine = round * ranks + rank;
    std::optional<io::LogStatistics> part;
    std::string read_error;
    if (mine < n) {
      try {
        part = io::ReadLogStatistics(o.data[mine], o.spec, options);
      } catch (const Error& e) {
        read_error = e.what();
      } catch (const std::bad_alloc&) {
        read_error = Where(o.data[mine]) + ": out of memory for its statistics";
      }
    }
    // The first log of the round that failed, on every rank, and its message.
    int failed = read_error.empty() ? INT_MAX : mine;
    MPI_Allreduce(MPI_IN_PLACE, &failed, 1, MPI_INT, MPI_MIN, MPI_COMM_WORLD);
    if (failed != INT_MAX) Agree(read_error, failed % ranks);
    if (rank != 0) {
      if (part) {
        SendBytes(io::StatisticsToBinary(part->file), 0);
        const std::vector<double> fields = ReadFields(*part);
        MPI_Send(fields.data(), kReadFields, MPI_DOUBLE, 0, kReadTag, MPI_COMM_WORLD);
      }
      continue;
    }
    for (int r = 0; r < ranks && round * ranks + r < n; ++r) {
      const int log = round * ranks + r;
      std::vector<double> fields(kReadFields);
      io::StatisticsFile file;
      try {
        if (r == 0) {
          fields = ReadFields(*part);
          file = std::move(part->file);
        } else {
          const std::string bytes = ReceiveBytes(r);
          MPI_Recv(fields.data(), kReadFields, MPI_DOUBLE, r, kReadTag, MPI_COMM_WORLD,
                   MPI_STATUS_IGNORE);
          file =
              io::StatisticsFromText(bytes, o.data[log] + " (from rank " + std::to_string(r) + ")");
        }
        if (!merge_error.empty()) continue;
        AddReadFields(totals, fields);
        if (log == 0) {
          merged = std::move(file);
        } else {
          io::MergeStatistics(merged, o.data.front(), file, o.data[log]);
        }
      } catch (const Error& e) {
        if (merge_error.empty()) merge_error = e.what();
      }
    }
  }

  // Rank 0 fits and writes; every rank learns how that went.
  std::string fit_error = merge_error;
  if (rank == 0 && fit_error.empty()) {
    try {
      cli::FitFromStatistics(o, std::move(merged), totals, false, start);
      if (!o.quiet) std::printf("ranks: %d\n", ranks);
    } catch (const Error& e) {
      fit_error = e.what();
    }
  }
  Agree(fit_error, 0);
}

}  // namespace
}  // namespace cml::mpi

int main(int argc, char** argv) {
  MPI_Init(&argc, &argv);
  int rank = 0, ranks = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &ranks);
  int code = 0;
  try {
    CLI::App app{
        "cml-mpi: cml fit on MPI: each rank reads its share of the logs, rank 0 merges the "
        "statistics in the order of the logs and fits (run it under mpirun)"};
    app.require_subcommand(1);
    app.set_version_flag("--version", cml::cli::kVersion);
    cml::cli::FitCommandOptions o;
    CLI::App* fit = app.add_subcommand(
        "fit", "cml fit's flags (--method lasso or ridge): the model of the logs given");
    cml::cli::AddFitFlags(fit, o, false);
    try {
      app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
      // Every rank parses the same arguments; rank 0 speaks.
      code = rank == 0 ? app.exit(e) : (e.get_exit_code() == 0 ? 0 : 2);
      MPI_Finalize();
      return code;
    }
    cml::mpi::RunFit(o, rank, ranks);
  } catch (const cml::Error& e) {
    if (rank == 0) std::fprintf(stderr, "cml-mpi: error: %s\n", e.what());
    code = 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "cml-mpi: internal error on rank %d: %s\n", rank, e.what());
    MPI_Abort(MPI_COMM_WORLD, 3);
  }
  MPI_Finalize();
  return code;
}
