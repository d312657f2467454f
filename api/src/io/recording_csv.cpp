#include <handlab/analysis/hand_model.h>
#include <handlab/api/errors.h>
#include <handlab/api/io/csv.h>
#include <handlab/api/io/recording_csv.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <limits>
#include <unordered_map>

namespace handlab::api::io {
namespace {

using analysis::kStations;

// Frames may arrive in any order, but an index far beyond what the rows seen so far could fill
// is a typo, not a recording: refusing it keeps one bad row from allocating gigabytes.
constexpr long long kMaxFrameLead = 100000;

// No trial lasts a day: a t beyond it is a unit or typing error (1e308), not a recording.
constexpr double kMaxTrialSeconds = 86400;

// A trial as it is being read: dense per-frame slots, each remembering the line that filled it.
struct TrialBuilder {
  TrialId id;
  std::size_t first_line = 0;
  std::size_t rows = 0;
  std::vector<double> t;            // per frame; NaN until a row of the frame is seen
  std::vector<double> q;            // 16·4 per frame
  std::vector<double> p;            // 16·3 per frame, when positions are present
  std::vector<std::uint32_t> line;  // 16 per frame; 0 = not seen
  bool closed = false;              // streamed out already (its rows have ended)

  void reserve_frame(std::size_t frame, bool positions) {
    if (frame < t.size()) return;
    const std::size_t n = std::max(frame + 1, 2 * t.size());
    t.resize(n, std::numeric_limits<double>::quiet_NaN());
    q.resize(n * kStations * 4);
    line.resize(n * kStations, 0);
    if (positions) p.resize(n * kStations * 3);
  }
};

class Reader {
 public:
  // sink: when set, each trial is handed over as soon as a row of another trial follows it.
  Reader(std::istream& in, std::string source, const TrialSink* sink)
      : lines_(in), source_(std::move(source)), sink_(sink) {}

  Recording read() {
    std::string_view line;
    if (!lines_.next(line)) throw InputError(source_, 0, "", "the file is empty (no header)");
    header(line);
    while (lines_.next(line)) {
      if (line.empty()) continue;
      split(line, fields_);
      if (fields_.size() != columns_.size())
        fail("", "expected " + std::to_string(columns_.size()) +
                     " fields as in the header, found " + std::to_string(fields_.size()));
      if (recording_.layout == CsvLayout::long_form)
        long_row();
      else
        wide_row();
    }
    return finish();
  }

 private:
  [[noreturn]] void fail(const std::string& field, const std::string& message) const {
    throw InputError(source_, lines_.line_number(), field, message);
  }

  void header(std::string_view line) {
    std::vector<std::string_view> names;
    split(line, names);
    for (auto n : names) columns_.emplace_back(n);
    recording_.layout =
        columns_.size() > 5 && columns_[5] == "s1_qw" ? CsvLayout::wide_form : CsvLayout::long_form;
    std::vector<std::string> expected = {"participant", "movement", "trial", "frame", "t"};
    if (recording_.layout == CsvLayout::long_form) {
      for (const char* c : {"station", "qw", "qx", "qy", "qz"}) expected.emplace_back(c);
      has_position_ = columns_.size() == expected.size() + 3;
      if (has_position_)
        for (const char* c : {"px", "py", "pz"}) expected.emplace_back(c);
    } else {
      for (int s = 1; s <= kStations; ++s)
        for (const char* c : {"qw", "qx", "qy", "qz"})
          expected.push_back("s" + std::to_string(s) + "_" + c);
    }
    for (std::size_t i = 0; i < expected.size(); ++i) {
      if (i >= columns_.size())
        fail(expected[i], "missing column '" + expected[i] + "' (column " + std::to_string(i + 1) +
                              " of the header)");
      if (columns_[i] != expected[i])
        fail(columns_[i], "column " + std::to_string(i + 1) + " must be '" + expected[i] +
                              "', found '" + excerpt(columns_[i]) + "'");
    }
    if (columns_.size() > expected.size())
      fail(columns_[expected.size()],
           "unexpected column '" + excerpt(columns_[expected.size()]) + "'");
  }

  double number(std::size_t i) const {
    const auto v = parse_double(fields_[i]);
    if (!v) fail(columns_[i], "not a finite number: '" + excerpt(fields_[i]) + "'");
    return *v;
  }

  long long integer(std::size_t i, long long lo, long long hi) const {
    const auto v = parse_int(fields_[i]);
    if (!v) fail(columns_[i], "not an integer: '" + excerpt(fields_[i]) + "'");
    if (*v < lo || *v > hi)
      fail(columns_[i], "must be " + std::to_string(lo) + ".." + std::to_string(hi) + ", found " +
                            std::to_string(*v));
    return *v;
  }

  // Participant codes and movement ids: letters, digits, '_' and (codes only) '-', as the
  // participant and protocol schemas require; at most `max` characters.
  std::string_view code(std::size_t i, std::size_t max, bool dash) const {
    const std::string_view f = fields_[i];
    if (f.empty()) fail(columns_[i], "must not be empty");
    if (f.size() > max) fail(columns_[i], "is longer than " + std::to_string(max) + " characters");
    for (const char c : f)
      if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || (dash && c == '-')))
        fail(columns_[i],
             "'" + excerpt(f) + "' may only hold letters, digits, '_'" + (dash ? " and '-'" : ""));
    return f;
  }

  // The builder of the row's trial; the previous row's trial is the fast path.
  TrialBuilder& trial_of_row() {
    const std::string_view participant = code(0, 32, true), movement = code(1, 16, false);
    const int trial = static_cast<int>(integer(2, 1, std::numeric_limits<int>::max()));
    if (current_ && current_->id.trial == trial && current_->id.participant == participant &&
        current_->id.movement == movement)
      return *current_;
    if (sink_ && current_) emit(*current_);
    key_.assign(participant).push_back('\x1f');
    key_.append(movement).push_back('\x1f');
    key_.append(std::to_string(trial));
    auto [it, added] = index_.try_emplace(key_, builders_.size());
    if (added) {
      TrialBuilder& b = builders_.emplace_back();
      b.id = TrialId{std::string(participant), std::string(movement), trial};
      b.first_line = lines_.line_number();
    }
    current_ = &builders_[it->second];
    if (current_->closed)
      fail(columns_[0], "the rows of " + describe(current_->id) + " (from line " +
                            std::to_string(current_->first_line) +
                            ") must be contiguous when streaming; this row comes after another "
                            "trial's");
    return *current_;
  }

  std::size_t frame_of_row(TrialBuilder& b) {
    const long long frame = integer(3, 0, std::numeric_limits<std::uint32_t>::max());
    if (frame > static_cast<long long>(b.rows) + kMaxFrameLead)
      fail(columns_[3], "frame " + std::to_string(frame) + " is far beyond the " +
                            std::to_string(b.rows) + " rows of " + describe(b.id) +
                            " read so far (frames run from 0 without gaps)");
    const auto f = static_cast<std::size_t>(frame);
    b.reserve_frame(f, has_position_);
    const double t = number(4);
    if (t < 0 || t > kMaxTrialSeconds)
      fail(columns_[4], "must be 0.." + std::to_string(static_cast<long long>(kMaxTrialSeconds)) +
                            " seconds from the trial's start, found " + excerpt(fields_[4]));
    if (std::isnan(b.t[f])) {
      b.t[f] = t;
    } else if (b.t[f] != t && recording_.layout == CsvLayout::long_form) {  // wide: a duplicate
      const std::uint32_t* lines = b.line.data() + f * kStations;
      std::string other;
      append_fixed(other, b.t[f], 9);
      fail(columns_[4], "frame " + std::to_string(f) + " of " + describe(b.id) + " has t = " +
                            excerpt(fields_[4]) + " here but t = " + other + " on line " +
                            std::to_string(*std::max_element(lines, lines + kStations)) +
                            " (the rows of one frame share its time)");
    }
    return f;
  }

  // Stores one station's sample of a frame: unit check, duplicate check.
  void sample(TrialBuilder& b, std::size_t f, int station, std::size_t q0, const char* what) {
    const std::size_t slot = f * kStations + static_cast<std::size_t>(station - 1);
    if (b.line[slot] != 0)
      fail(columns_[q0 - (recording_.layout == CsvLayout::long_form ? 1 : 0)],
           std::string("duplicate row: ") + describe(b.id) + ", frame " + std::to_string(f) + ", " +
               what + " already given on line " + std::to_string(b.line[slot]));
    const analysis::Quat raw(number(q0), number(q0 + 1), number(q0 + 2), number(q0 + 3));
    if (!analysis::checked_unit(raw))
      fail(columns_[q0], "quaternion (" + std::string(what) + ") has norm " +
                             std::to_string(raw.norm()) + ", not within 1e-3 of 1");
    std::copy(raw.data(), raw.data() + 4, b.q.begin() + static_cast<std::ptrdiff_t>(slot * 4));
    b.line[slot] = static_cast<std::uint32_t>(lines_.line_number());
  }

  void long_row() {
    TrialBuilder& b = trial_of_row();
    const std::size_t f = frame_of_row(b);
    const int station = static_cast<int>(integer(5, 1, kStations));
    sample(b, f, station, 6, ("station " + std::to_string(station)).c_str());
    if (has_position_) {
      const std::size_t slot = f * kStations + static_cast<std::size_t>(station - 1);
      for (std::size_t k = 0; k < 3; ++k) b.p[slot * 3 + k] = number(10 + k);
    }
    ++b.rows;
  }

  void wide_row() {
    TrialBuilder& b = trial_of_row();
    const std::size_t f = frame_of_row(b);
    for (int s = 1; s <= kStations; ++s)
      sample(b, f, s, 5 + 4 * static_cast<std::size_t>(s - 1),
             s == 1 ? "the frame" : ("station " + std::to_string(s)).c_str());
    b.rows += kStations;
  }

  // Completeness: frames 0..n−1, each with all 16 stations; then the dense arrays.
  Recording finish() {
    for (TrialBuilder& b : builders_)
      if (!b.closed) emit(b);
    return std::move(recording_);
  }

  // Completeness (frames 0..n−1, each with all 16 stations), then the dense arrays, to the sink
  // or the recording. The builder's memory is released.
  void emit(TrialBuilder& b) {
    {
      std::size_t n = b.t.size();
      while (n > 0 && std::isnan(b.t[n - 1])) --n;
      for (std::size_t f = 0; f < n; ++f) {
        const std::uint32_t* lines = b.line.data() + f * kStations;
        std::uint32_t any = 0;
        for (int s = 0; s < kStations; ++s) any = std::max(any, lines[s]);
        if (any == 0)
          throw InputError(source_, b.first_line, "frame",
                           describe(b.id) + ": frame " + std::to_string(f) +
                               " has no rows (frames must run from 0 to " + std::to_string(n - 1) +
                               " without gaps)");
        for (int s = 0; s < kStations; ++s)
          if (lines[s] == 0)
            throw InputError(source_, any, "station",
                             describe(b.id) + ", frame " + std::to_string(f) + ": station " +
                                 std::to_string(s + 1) + " is missing");
      }
      TrialSamples t;
      t.id = std::move(b.id);
      t.first_line = b.first_line;
      t.t.assign(b.t.begin(), b.t.begin() + static_cast<std::ptrdiff_t>(n));
      const auto rows = static_cast<Eigen::Index>(n * kStations);
      t.raw = Eigen::Map<const analysis::Quats>(b.q.data(), rows, 4);
      if (has_position_) t.position = Eigen::Map<const analysis::Vec3s>(b.p.data(), rows, 3);
      const std::size_t first_line = b.first_line;
      TrialId id = t.id;
      b = TrialBuilder{};
      b.id = std::move(id);  // kept for the contiguity message
      b.first_line = first_line;
      b.closed = true;
      if (sink_)
        (*sink_)(std::move(t));
      else
        recording_.trials.push_back(std::move(t));
    }
  }

  LineReader lines_;
  std::string source_;
  std::vector<std::string> columns_;
  std::vector<std::string_view> fields_;
  bool has_position_ = false;
  Recording recording_;
  std::vector<TrialBuilder> builders_;
  std::unordered_map<std::string, std::size_t> index_;
  std::string key_;
  TrialBuilder* current_ = nullptr;
  const TrialSink* sink_;
};

}  // namespace

std::string describe(const TrialId& id) {
  return "participant " + id.participant + ", movement " + id.movement + ", trial " +
         std::to_string(id.trial);
}

Recording read_recording_csv(std::istream& in, const std::string& source) {
  return Reader(in, source, nullptr).read();
}

CsvLayout stream_recording_csv(std::istream& in, const std::string& source,
                               const TrialSink& on_trial) {
  return Reader(in, source, &on_trial).read().layout;
}

}  // namespace handlab::api::io
