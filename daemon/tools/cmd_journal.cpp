// palvol journal show|export: reads palvold's journal (docs/modbus.md, "Journal") without changing it.
#include "cli.hpp"

#include "journal.hpp"

#include <cstdio>
#include <ctime>
#include <filesystem>
#include <iostream>

namespace palvol::cli {

namespace {

std::string iso_time(std::int64_t ns) {
  const std::time_t s = static_cast<std::time_t>(ns / 1'000'000'000);
  std::tm tm{};
  gmtime_r(&s, &tm);
  char buf[96];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday, tm.tm_hour,
                tm.tm_min, tm.tm_sec, static_cast<int>((ns / 1'000'000) % 1000));
  return buf;
}

const char* kind_name(daemon::RecordKind k) {
  switch (k) {
    case daemon::RecordKind::Result: return "result";
    case daemon::RecordKind::Ack: return "ack";
    case daemon::RecordKind::Checkpoint: return "checkpoint";
    case daemon::RecordKind::Extension: return "extension";
    case daemon::RecordKind::Event: return "event";
  }
  return "?";
}

// A CSV field: quoted, a quote doubled (a load ID may hold both quotes and commas).
std::string csv_text(const char* s) {
  std::string out = "\"";
  for (; *s; ++s) out += *s == '"' ? std::string("\"\"") : std::string(1, *s);
  return out + "\"";
}

std::string known(std::int16_t v, double scale = 1.0) {
  if (v == daemon::kNotKnown) return "";
  char b[32];
  std::snprintf(b, sizeof b, scale == 1.0 ? "%.0f" : "%.1f", v * scale);
  return b;
}

// The columns after drift_mm (results before the extension record existed leave them empty).
std::string extension_columns(const daemon::JournalRecord& r) {
  if (!r.extended) return ",,,,,,,,,,,,,,,";
  char id[daemon::kLoadIdChars + 1];
  daemon::load_id_text(r.load_id, id);
  std::string out = "," + csv_text(id) + "," + std::to_string(r.trigger_count);
  for (const std::int16_t v : r.offset_mm) out += "," + known(v);
  out += "," + known(r.rotation_01deg, 0.1);
  for (const std::int16_t v : r.overhang_mm) out += "," + known(v);
  out += "," + known(r.speed_mm_s) + "," + std::to_string(r.legal);
  char why[16];
  std::snprintf(why, sizeof why, "%04x", r.legal_why_not);
  out += std::string(",") + why;
  for (const std::uint16_t v : r.rounded_mm) out += "," + std::to_string(v);
  return out;
}

const Command kJournal{"palvol journal",
                       "usage: palvol journal show FILE\n"
                       "       palvol journal export --csv FILE\n"
                       "  palvold's measurement journal FILE (its journal.path) read without changing it: every\n"
                       "  record, or the results as CSV. Exit 0, 3 when a damaged record was skipped (on stderr).\n"};
const Command kShow{"palvol journal show",
                    "usage: palvol journal show FILE\n"
                    "  every record of palvold's journal FILE, then how many, the last sequence and acknowledgement\n"};
const Command kExport{"palvol journal export",
                      "usage: palvol journal export --csv FILE\n"
                      "  the results of palvold's journal FILE as CSV, one line per result, with a header line\n",
                      {},
                      {"csv"}};

// FILE must be there and a file: palvold starts a missing journal afresh, the tool has nothing to read.
Result<> journal_file(const std::string& path) {
  std::error_code ec;
  const auto st = std::filesystem::status(path, ec);
  if (!std::filesystem::exists(st))
    return fail(path + ": no such file (expected palvold's journal, the journal.path of its configuration)");
  if (!std::filesystem::is_regular_file(st)) return fail(path + ": not a file (expected palvold's journal)");
  return {};
}

}  // namespace

int cmd_journal(const std::vector<std::string>& argv) {
  if (auto code = no_subcommand(kJournal, argv, {"show", "export"})) return *code;
  const bool csv = argv[0] == "export";
  const Args args(csv ? kExport : kShow, after_first(argv));
  if (auto code = args.exit_now()) return *code;
  const auto& pos = args.positional();
  if (csv && !args.flag("csv")) return args.usage_error("export needs --csv (the only format)");
  if (pos.size() != 1)
    return args.usage_error(pos.empty() ? "no journal FILE" : "one journal FILE, got " + std::to_string(pos.size()));
  const std::string& file = pos[0];
  if (auto ok = journal_file(file); !ok) return args.bad(ok.error());
  auto scan = daemon::scan_journal(file);
  if (!scan) return args.bad(scan.error());
  const auto state = daemon::replay(*scan);
  const auto acked = [&](std::uint32_t seq) { return seq <= state.last_acked; };
  char reasons[256];
  if (csv) {
    std::printf(
        "sequence,time_utc,volume_cm3,length_mm,width_mm,height_mm,valid,quality,method,compute_ms,calibration_id,"
        "acknowledged,drift_camera,drift_mm,load_id,trigger_count,offset_x_mm,offset_y_mm,rotation_deg,overhang_px_mm,"
        "overhang_nx_mm,overhang_py_mm,overhang_ny_mm,speed_mm_s,legal,legal_why_not,rounded_length_mm,rounded_width_mm,"
        "rounded_height_mm\n");
    for (const auto& r : scan->records) {
      if (r.kind != daemon::RecordKind::Result) continue;
      const std::string drift_camera = r.drift_camera > 0 ? std::to_string(r.drift_camera - 1) : "";
      std::printf("%u,%s,%u,%u,%u,%u,%u,\"%s\",%s,%.1f,%08x,%d,%s,%.1f%s\n", r.sequence, iso_time(r.time_ns).c_str(),
                  r.volume_cm3, r.length_mm, r.width_mm, r.height_mm, r.valid, quality_text(r.reasons, reasons),
                  method_name(static_cast<VolumeMethod>(r.method)), r.compute_time_100us / 10.0, r.calibration_id,
                  acked(r.sequence) ? 1 : 0, drift_camera.c_str(), r.drift_100um / 10.0, extension_columns(r).c_str());
    }
  } else {
    std::printf("journal %s: %zu records, last sequence %u, last acknowledged %u, %zu unacknowledged\n", file.c_str(),
                scan->records.size(), state.last_sequence, state.last_acked, state.unacked.size());
    for (const auto& r : scan->records) {
      if (r.kind == daemon::RecordKind::Result) {
        char drift[48] = "drift -";
        if (r.drift_camera > 0)
          std::snprintf(drift, sizeof drift, "drift %.1f mm (camera %d)", r.drift_100um / 10.0, r.drift_camera - 1);
        char id[daemon::kLoadIdChars + 1] = "";
        daemon::load_id_text(r.load_id, id);
        std::string ext;
        if (r.extended) ext = std::string("  id \"") + id + "\"" + (r.legal ? "  legal for trade" : "");
        std::printf("  %-10s seq %6u  %s  %9u cm3  %4u x %4u x %4u mm  %s%s%s  %s  %.1f ms  cal %08x  %s%s%s\n",
                    kind_name(r.kind), r.sequence, iso_time(r.time_ns).c_str(), r.volume_cm3, r.length_mm, r.width_mm,
                    r.height_mm, r.valid ? "valid" : "NOT VALID", r.reasons ? ": " : "", quality_text(r.reasons, reasons),
                    method_name(static_cast<VolumeMethod>(r.method)), r.compute_time_100us / 10.0, r.calibration_id, drift,
                    ext.c_str(), acked(r.sequence) ? "" : "  (unacknowledged)");
      } else if (r.kind == daemon::RecordKind::Event) {
        char id[daemon::kLoadIdChars + 1];
        daemon::load_id_text(r.load_id, id);
        std::printf("  %-10s trigger %u refused (%s)  %s  fault %u  id \"%s\"  after seq %u\n", kind_name(r.kind),
                    r.trigger_count, daemon::refusal_name(r.refusal), iso_time(r.time_ns).c_str(), r.fault_code, id, r.sequence);
      } else if (r.kind == daemon::RecordKind::Ack)
        std::printf("  %-10s seq %6u  %s\n", kind_name(r.kind), r.sequence, iso_time(r.time_ns).c_str());
      else
        std::printf("  %-10s last sequence %u, last acknowledged %u (rotation)\n", kind_name(r.kind), r.sequence, r.last_acked);
    }
  }
  for (const auto& issue : scan->issues)
    std::fprintf(stderr, "palvol journal: %s: offset %llu: %s\n", file.c_str(), static_cast<unsigned long long>(issue.offset),
                 issue.what.c_str());
  return scan->issues.empty() ? 0 : 3;
}

}  // namespace palvol::cli
