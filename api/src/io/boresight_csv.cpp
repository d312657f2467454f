#include <handlab/api/errors.h>
#include <handlab/api/io/boresight_csv.h>
#include <handlab/api/io/csv.h>

#include <array>

namespace handlab::api::io {

analysis::Boresight read_boresight_csv(std::istream& in, const std::string& source) {
  static const std::array<std::string_view, 5> kColumns{"station", "qw", "qx", "qy", "qz"};
  LineReader lines(in);
  std::vector<std::string_view> f;
  std::string_view line;
  if (!lines.next(line)) throw InputError(source, 0, "", "the file is empty (no header)");
  split(line, f);
  for (std::size_t i = 0; i < kColumns.size(); ++i) {
    if (i >= f.size() || f[i] != kColumns[i])
      throw InputError(source, 1, std::string(kColumns[i]),
                       "the header must be 'station,qw,qx,qy,qz'");
  }
  if (f.size() != kColumns.size())
    throw InputError(source, 1, std::string(f[kColumns.size()]), "unexpected column");

  analysis::Boresight b = analysis::identity_boresight();
  std::array<std::size_t, analysis::kStations> seen{};
  while (lines.next(line)) {
    if (line.empty()) continue;
    const std::size_t n = lines.line_number();
    split(line, f);
    if (f.size() != kColumns.size())
      throw InputError(source, n, "", "expected 5 fields, found " + std::to_string(f.size()));
    const auto station = parse_int(f[0]);
    if (!station || *station < 1 || *station > analysis::kStations)
      throw InputError(source, n, "station",
                       "must be an integer 1..16, found '" + excerpt(f[0]) + "'");
    const auto s = static_cast<std::size_t>(*station - 1);
    if (seen[s])
      throw InputError(source, n, "station",
                       "station " + std::to_string(*station) + " already given on line " +
                           std::to_string(seen[s]));
    analysis::Quat q;
    for (int k = 0; k < 4; ++k) {
      const auto v = parse_double(f[static_cast<std::size_t>(k + 1)]);
      if (!v)
        throw InputError(
            source, n, std::string(kColumns[static_cast<std::size_t>(k + 1)]),
            "not a finite number: '" + excerpt(f[static_cast<std::size_t>(k + 1)]) + "'");
      q[k] = *v;
    }
    const auto unit = analysis::checked_unit(q);
    if (!unit)
      throw InputError(
          source, n, "qw",
          "quaternion has norm " + std::to_string(q.norm()) + ", not within 1e-3 of 1");
    b[s] = *unit;
    seen[s] = n;
  }
  for (std::size_t s = 0; s < seen.size(); ++s)
    if (!seen[s])
      throw InputError(source, 0, "station",
                       "station " + std::to_string(s + 1) + " is missing (16 rows are needed)");
  return b;
}

}  // namespace handlab::api::io
