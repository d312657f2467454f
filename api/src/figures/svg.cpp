#include <handlab/api/figures/figure.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>

namespace handlab::api::figures {

std::string xml_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

namespace {

constexpr const char* kFont = "DejaVu Sans, Helvetica, Arial, sans-serif";

std::string num(double v) {  // coordinates: 0.01 px is plenty
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f", v);
  return buf;
}

std::string tick_label(double v) {
  if (v == 0) return "0";
  char buf[32];
  const double a = std::abs(v);
  if (a >= 1e-3 && a < 1e5)
    std::snprintf(buf, sizeof buf, "%.4g", v);
  else
    std::snprintf(buf, sizeof buf, "%.0e", v);
  return buf;
}

// Linear ticks at 1, 2 or 5 × 10^n, about `target` of them.
std::vector<double> linear_ticks(double lo, double hi, int target, bool integers) {
  const double raw = (hi - lo) / target;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * mag >= raw) {
      step = m * mag;
      break;
    }
  if (integers) step = std::max(1.0, std::round(step));
  std::vector<double> ticks;
  for (double t = std::ceil(lo / step - 1e-9) * step; t <= hi + step * 1e-9; t += step)
    ticks.push_back(std::abs(t) < step * 1e-9 ? 0.0 : t);
  return ticks;
}

struct Scale {
  double lo, hi, from, to;
  bool log;
  double operator()(double v) const {
    const double a = log ? std::log10(lo) : lo, b = log ? std::log10(hi) : hi;
    const double x = log ? std::log10(v) : v;
    return from + (x - a) / (b - a) * (to - from);
  }
};

// The data range of an axis (positive values only on a log axis), widened when flat.
std::pair<double, double> range(const std::vector<double>& values, const Axis& a, bool pad) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (double v : values)
    if (std::isfinite(v) && (!a.log || v > 0)) lo = std::min(lo, v), hi = std::max(hi, v);
  if (!std::isfinite(lo)) lo = a.log ? 1 : 0, hi = a.log ? 10 : 1;
  if (a.log) {
    lo = std::pow(10.0, std::floor(std::log10(lo)));
    hi = std::pow(10.0, std::ceil(std::log10(hi)));
    if (hi <= lo) hi = lo * 10;
  } else {
    if (hi <= lo) lo -= 0.5, hi += 0.5;
    if (pad) {
      const double m = 0.05 * (hi - lo);
      lo -= m, hi += m;
    }
  }
  return {a.min.value_or(lo), a.max.value_or(hi)};
}

class Svg {
 public:
  Svg(double w, double h) {
    s_ << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" "
       << "width=\"" << num(w) << "\" height=\"" << num(h) << "\" viewBox=\"0 0 " << num(w) << ' '
       << num(h) << "\" font-family=\"" << kFont << "\">\n<rect width=\"100%\" height=\"100%\" "
       << "fill=\"white\"/>\n";
  }
  void line(double x1, double y1, double x2, double y2, const std::string& stroke, double width,
            const std::string& extra = "") {
    s_ << "<line x1=\"" << num(x1) << "\" y1=\"" << num(y1) << "\" x2=\"" << num(x2) << "\" y2=\""
       << num(y2) << "\" stroke=\"" << stroke << "\" stroke-width=\"" << num(width) << "\"" << extra
       << "/>\n";
  }
  void text(double x, double y, const std::string& t, int size, const std::string& anchor,
            const std::string& extra = "") {
    s_ << "<text x=\"" << num(x) << "\" y=\"" << num(y) << "\" font-size=\"" << size
       << "\" text-anchor=\"" << anchor << "\"" << extra << ">" << xml_escape(t) << "</text>\n";
  }
  std::ostringstream& raw() { return s_; }
  std::string finish() {
    s_ << "</svg>\n";
    return s_.str();
  }

 private:
  std::ostringstream s_;
};

struct Frame {
  double left, right, top, bottom;
};

// The plot of a chart with its category labels slanted at −45° below it: room under it and to
// its left for the longest label (11 px DejaVu Sans, about 6.6 px a character).
Frame category_frame(const Figure& f, const std::vector<std::string>& categories,
                     bool with_legend) {
  std::size_t longest = 0;
  for (const auto& c : categories) longest = std::max(longest, c.size());
  const double extent = 0.71 * 6.6 * static_cast<double>(longest);
  const double right = f.width - (with_legend ? 150.0 : 24.0);
  const double slot = (right - 72) / std::max<double>(1, static_cast<double>(categories.size()));
  return {std::max(72.0, extent - slot / 2 + 8), right, 44,
          f.height - std::max(120.0, extent + 48)};
}

void draw_axes(Svg& svg, const Figure& f, const Frame& p, const Scale& y, bool x_numeric,
               const Scale* x) {
  svg.text((p.left + p.right) / 2, 26, f.title, 15, "middle", " font-weight=\"bold\"");
  const std::vector<double> yt = f.y.log ? [&] {
    std::vector<double> t;
    for (double v = y.lo; v <= y.hi * 1.0000001; v *= 10) t.push_back(v);
    return t;
  }()
                                         : linear_ticks(y.lo, y.hi, 6, f.y.integer_ticks);
  for (double v : yt) {
    const double py = y(v);
    svg.line(p.left, py, p.right, py, "#e6e6e6", 1);
    svg.text(p.left - 8, py + 4, tick_label(v), 12, "end");
  }
  if (x_numeric) {
    for (double v : linear_ticks(x->lo, x->hi, 8, f.x.integer_ticks)) {
      const double px = (*x)(v);
      svg.line(px, p.bottom, px, p.bottom + 5, "black", 1);
      svg.text(px, p.bottom + 20, tick_label(v), 12, "middle");
    }
  }
  svg.line(p.left, p.bottom, p.right, p.bottom, "black", 1);
  svg.line(p.left, p.top, p.left, p.bottom, "black", 1);
  svg.text((p.left + p.right) / 2, f.height - 12, f.x.label, 14, "middle");
  svg.text(18, (p.top + p.bottom) / 2, f.y.label, 14, "middle",
           " transform=\"rotate(-90 18 " + num((p.top + p.bottom) / 2) + ")\"");
}

void legend(Svg& svg, const std::vector<std::string>& labels, double x, double y) {
  for (std::size_t i = 0; i < labels.size(); ++i) {
    const double ly = y + 20.0 * static_cast<double>(i);
    const std::string& c = palette()[i % palette().size()];
    svg.line(x, ly, x + 22, ly, c, 3);
    svg.text(x + 28, ly + 4, labels[i], 12, "start");
  }
}

std::string xy_svg(const Figure& f) {
  std::vector<double> xs, ys;
  std::vector<std::string> labels;
  for (const auto& s : f.series) {
    xs.insert(xs.end(), s.x.begin(), s.x.end());
    ys.insert(ys.end(), s.y.begin(), s.y.end());
    labels.push_back(s.label);
  }
  const bool with_legend = f.series.size() > 1 || (!labels.empty() && !labels[0].empty());
  const Frame p{72, f.width - (with_legend ? 170.0 : 24.0), 44, f.height - 56};
  const auto [x0, x1] = range(xs, f.x, false);
  const auto [y0, y1] = range(ys, f.y, true);
  const Scale x{x0, x1, p.left, p.right, f.x.log}, y{y0, y1, p.bottom, p.top, f.y.log};
  Svg svg(f.width, f.height);
  draw_axes(svg, f, p, y, true, &x);
  for (std::size_t i = 0; i < f.series.size(); ++i) {
    const auto& s = f.series[i];
    const std::string& c = palette()[i % palette().size()];
    auto& out = svg.raw();
    out << "<g class=\"series\" data-label=\"" << xml_escape(s.label) << "\" data-points=\""
        << s.x.size() << "\">\n";
    std::string points;
    for (std::size_t k = 0; k < s.x.size() && k < s.y.size(); ++k)
      if (std::isfinite(s.x[k]) && std::isfinite(s.y[k]) && (!f.y.log || s.y[k] > 0))
        points += num(x(s.x[k])) + "," + num(y(s.y[k])) + " ";
    if (s.mark != Mark::points)
      out << "<polyline fill=\"none\" stroke=\"" << c << "\" stroke-width=\"2\" points=\"" << points
          << "\"/>\n";
    if (s.mark != Mark::line)
      for (std::size_t k = 0; k < s.x.size() && k < s.y.size(); ++k)
        if (std::isfinite(s.x[k]) && std::isfinite(s.y[k]) && (!f.y.log || s.y[k] > 0))
          out << "<circle cx=\"" << num(x(s.x[k])) << "\" cy=\"" << num(y(s.y[k]))
              << "\" r=\"3\" fill=\"" << c << "\"/>\n";
    out << "</g>\n";
  }
  if (with_legend) legend(svg, labels, p.right + 16, p.top + 8);
  return svg.finish();
}

std::string box_svg(const Figure& f) {
  std::vector<std::string> categories, groups;
  std::vector<double> ys;
  for (const auto& b : f.boxes) {
    if (std::find(categories.begin(), categories.end(), b.category) == categories.end())
      categories.push_back(b.category);
    if (std::find(groups.begin(), groups.end(), b.group) == groups.end()) groups.push_back(b.group);
    ys.insert(ys.end(), {b.low, b.high});
    ys.insert(ys.end(), b.outliers.begin(), b.outliers.end());
  }
  const bool with_legend = groups.size() > 1;
  const Frame p = category_frame(f, categories, with_legend);
  const auto [y0, y1] = range(ys, f.y, true);
  const Scale y{y0, y1, p.bottom, p.top, f.y.log};
  Svg svg(f.width, f.height);
  draw_axes(svg, f, p, y, false, nullptr);
  const double slot =
      (p.right - p.left) / std::max<double>(1, static_cast<double>(categories.size()));
  const double w = slot * 0.8 / std::max<double>(1, static_cast<double>(groups.size()));
  for (std::size_t c = 0; c < categories.size(); ++c) {
    const double cx = p.left + slot * (static_cast<double>(c) + 0.5);
    svg.text(cx, p.bottom + 14, categories[c], 11, "end",
             " transform=\"rotate(-45 " + num(cx) + " " + num(p.bottom + 14) + ")\"");
  }
  for (const auto& b : f.boxes) {
    const auto c = static_cast<double>(std::find(categories.begin(), categories.end(), b.category) -
                                       categories.begin());
    const auto g =
        static_cast<std::size_t>(std::find(groups.begin(), groups.end(), b.group) - groups.begin());
    const double x0 = p.left + slot * (c + 0.1) + w * static_cast<double>(g);
    const double mid = x0 + w / 2;
    const std::string& colour = palette()[g % palette().size()];
    auto& out = svg.raw();
    out << "<g class=\"box\" data-category=\"" << xml_escape(b.category) << "\" data-group=\""
        << xml_escape(b.group) << "\">\n";
    svg.line(mid, y(b.low), mid, y(b.q1), "black", 1);
    svg.line(mid, y(b.q3), mid, y(b.high), "black", 1);
    svg.line(x0 + w * 0.25, y(b.low), x0 + w * 0.75, y(b.low), "black", 1);
    svg.line(x0 + w * 0.25, y(b.high), x0 + w * 0.75, y(b.high), "black", 1);
    out << "<rect x=\"" << num(x0 + w * 0.1) << "\" y=\"" << num(y(b.q3)) << "\" width=\""
        << num(w * 0.8) << "\" height=\"" << num(std::max(0.5, y(b.q1) - y(b.q3))) << "\" fill=\""
        << colour << "\" fill-opacity=\"0.55\" stroke=\"black\"/>\n";
    svg.line(x0 + w * 0.1, y(b.median), x0 + w * 0.9, y(b.median), "black", 2);
    for (double o : b.outliers)
      out << "<circle cx=\"" << num(mid) << "\" cy=\"" << num(y(o))
          << "\" r=\"2\" fill=\"none\" stroke=\"black\"/>\n";
    out << "</g>\n";
  }
  if (with_legend) legend(svg, groups, p.right + 16, p.top + 8);
  return svg.finish();
}

// Bars over categories, one colour per series; slots and labels as the box plots'.
std::string bar_svg(const Figure& f) {
  std::vector<double> ys{0.0};
  for (const auto& s : f.series) ys.insert(ys.end(), s.y.begin(), s.y.end());
  const bool with_legend = f.series.size() > 1;
  const Frame p = category_frame(f, f.categories, with_legend);
  const auto [y0, y1] = range(ys, f.y, false);
  const Scale y{y0, y1 + (y1 - y0) * 0.05, p.bottom, p.top, false};
  Svg svg(f.width, f.height);
  draw_axes(svg, f, p, y, false, nullptr);
  const double slot =
      (p.right - p.left) / std::max<double>(1, static_cast<double>(f.categories.size()));
  const double w = slot * 0.8 / std::max<double>(1, static_cast<double>(f.series.size()));
  for (std::size_t c = 0; c < f.categories.size(); ++c) {
    const double cx = p.left + slot * (static_cast<double>(c) + 0.5);
    svg.text(cx, p.bottom + 14, f.categories[c], 11, "end",
             " transform=\"rotate(-45 " + num(cx) + " " + num(p.bottom + 14) + ")\"");
  }
  std::vector<std::string> labels;
  for (std::size_t i = 0; i < f.series.size(); ++i) {
    const Series& s = f.series[i];
    labels.push_back(s.label);
    auto& out = svg.raw();
    out << "<g class=\"series\" data-label=\"" << xml_escape(s.label) << "\" fill=\""
        << palette()[i % palette().size()] << "\">\n";
    for (std::size_t c = 0; c < s.y.size() && c < f.categories.size(); ++c) {
      const double top = y(std::max(s.y[c], 0.0)), base = y(std::min(s.y[c], 0.0));
      out << "<rect x=\""
          << num(p.left + slot * (static_cast<double>(c) + 0.1) + w * static_cast<double>(i))
          << "\" y=\"" << num(top) << "\" width=\"" << num(w * 0.9) << "\" height=\""
          << num(std::max(0.5, base - top)) << "\" data-category=\"" << xml_escape(f.categories[c])
          << "\" data-value=\"" << s.y[c] << "\"/>\n";
    }
    out << "</g>\n";
  }
  if (with_legend) legend(svg, labels, p.right + 16, p.top + 8);
  return svg.finish();
}

// Viridis at t in [0, 1] (perceptually uniform, colour-blind safe), from five of its stops.
std::string viridis(double t) {
  static constexpr double stops[5][3] = {
      {68, 1, 84}, {59, 82, 139}, {33, 145, 140}, {94, 201, 98}, {253, 231, 37}};
  t = std::clamp(std::isfinite(t) ? t : 0.0, 0.0, 1.0) * 4.0;
  const int i = std::min(3, static_cast<int>(t));
  const double u = t - i;
  char buf[8];
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x",
                static_cast<int>(std::lround(stops[i][0] + u * (stops[i + 1][0] - stops[i][0]))),
                static_cast<int>(std::lround(stops[i][1] + u * (stops[i + 1][1] - stops[i][1]))),
                static_cast<int>(std::lround(stops[i][2] + u * (stops[i + 1][2] - stops[i][2]))));
  return buf;
}

// A value per row × category: the cell coloured on viridis between the smallest and largest
// value, its value written in it; a colour bar on the right.
std::string heatmap_svg(const Figure& f) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const auto& r : f.cells)
    for (double v : r)
      if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
  if (!std::isfinite(lo)) lo = 0, hi = 1;
  if (hi <= lo) hi = lo + 1;
  const Frame p{110, f.width - 90, 44, f.height - 110};
  Svg svg(f.width, f.height);
  svg.text((p.left + p.right) / 2, 26, f.title, 15, "middle", " font-weight=\"bold\"");
  const double cw =
      (p.right - p.left) / std::max<double>(1, static_cast<double>(f.categories.size()));
  const double ch = (p.bottom - p.top) / std::max<double>(1, static_cast<double>(f.rows.size()));
  const int font = static_cast<int>(std::clamp(std::min(cw / 3.2, ch * 0.6), 6.0, 12.0));
  auto& out = svg.raw();
  for (std::size_t r = 0; r < f.rows.size(); ++r) {
    const double top = p.top + ch * static_cast<double>(r);
    svg.text(p.left - 6, top + ch / 2 + 4, f.rows[r], std::min(12, font + 2), "end");
    for (std::size_t c = 0; c < f.categories.size(); ++c) {
      const double v = r < f.cells.size() && c < f.cells[r].size() ? f.cells[r][c] : NAN;
      const double left = p.left + cw * static_cast<double>(c);
      const double t = (v - lo) / (hi - lo);
      out << "<rect x=\"" << num(left) << "\" y=\"" << num(top) << "\" width=\"" << num(cw)
          << "\" height=\"" << num(ch) << "\" fill=\""
          << (std::isfinite(v) ? viridis(t) : "#ffffff") << "\" data-row=\""
          << xml_escape(f.rows[r]) << "\" data-category=\"" << xml_escape(f.categories[c])
          << "\" data-value=\"" << v << "\"/>\n";
      if (std::isfinite(v) && font >= 7) {
        char buf[16];
        std::snprintf(buf, sizeof buf, "%.1f", v);
        svg.text(left + cw / 2, top + ch / 2 + font / 3.0, buf, font, "middle",
                 t > 0.6 ? " fill=\"black\"" : " fill=\"white\"");
      }
    }
  }
  for (std::size_t c = 0; c < f.categories.size(); ++c) {
    const double cx = p.left + cw * (static_cast<double>(c) + 0.5);
    svg.text(cx, p.bottom + 14, f.categories[c], 11, "end",
             " transform=\"rotate(-45 " + num(cx) + " " + num(p.bottom + 14) + ")\"");
  }
  svg.text((p.left + p.right) / 2, f.height - 12, f.x.label, 14, "middle");
  svg.text(18, (p.top + p.bottom) / 2, f.y.label, 14, "middle",
           " transform=\"rotate(-90 18 " + num((p.top + p.bottom) / 2) + ")\"");
  for (int i = 0; i < 50; ++i) {  // colour bar, largest at the top
    const double top = p.top + (p.bottom - p.top) * i / 50.0;
    out << "<rect x=\"" << num(p.right + 16) << "\" y=\"" << num(top) << "\" width=\"14\" height=\""
        << num((p.bottom - p.top) / 50.0 + 0.5) << "\" fill=\"" << viridis(1.0 - i / 50.0)
        << "\"/>\n";
  }
  svg.text(p.right + 34, p.top + 10, tick_label(hi), 11, "start");
  svg.text(p.right + 34, p.bottom, tick_label(lo), 11, "start");
  return svg.finish();
}

// Two views side by side: dorsal (looking down −Z: +X up the page, +Y, the thumb side, to the
// left) and radial (from +Y: +X to the right, +Z up). Each hand is its digits as polylines.
std::string hand_svg(const Figure& f) {
  struct View {
    const char* name;
    int right, up;  // source axes on screen, with sign: 1 = X, 2 = Y, 3 = Z
  };
  const View views[] = {{"dorsal view", -2, 1}, {"radial view", 1, 3}};
  std::vector<std::vector<std::array<double, 6>>> points;
  for (const auto& h : f.hands) points.push_back(hand_points(h.posture_deg));
  const auto coord = [](const std::array<double, 6>& seg, int axis, bool end) {
    const double v = seg[static_cast<std::size_t>(std::abs(axis) - 1 + (end ? 3 : 0))];
    return axis < 0 ? -v : v;
  };
  Svg svg(f.width, f.height);
  svg.text(f.width / 2, 26, f.title, 15, "middle", " font-weight=\"bold\"");
  const double panel = (f.width - 24) / 2, top = 50,
               bottom = f.height - (f.hands.size() > 1 ? 50 : 20);
  const std::vector<std::vector<int>> digits{{1},        {2, 3, 4},    {5, 6, 7},
                                             {8, 9, 10}, {11, 12, 13}, {14, 15, 16}};
  for (std::size_t v = 0; v < 2; ++v) {
    double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
    for (const auto& hand : points)
      for (const auto& seg : hand)
        for (bool end : {false, true}) {
          x0 = std::min(x0, coord(seg, views[v].right, end)),
          x1 = std::max(x1, coord(seg, views[v].right, end));
          y0 = std::min(y0, coord(seg, views[v].up, end)),
          y1 = std::max(y1, coord(seg, views[v].up, end));
        }
    const double left = 12 + panel * static_cast<double>(v) + 10, width = panel - 20;
    const double scale =
        std::min(width / std::max(1.0, x1 - x0), (bottom - top - 20) / std::max(1.0, y1 - y0));
    const double cx = left + width / 2 - scale * (x0 + x1) / 2,
                 cy = top + 20 + (bottom - top - 20) / 2 + scale * (y0 + y1) / 2;
    svg.text(left + width / 2, top + 4, views[v].name, 13, "middle");
    for (std::size_t h = 0; h < points.size(); ++h) {
      const std::string colour =
          f.hands[h].label == "mean" ? "#7f7f7f" : palette()[h % palette().size()];
      auto& out = svg.raw();
      out << "<g class=\"hand\" data-label=\"" << xml_escape(f.hands[h].label) << "\" data-view=\""
          << views[v].name << "\">\n";
      for (const auto& digit : digits) {
        std::string line;
        const auto& first = points[h][static_cast<std::size_t>(digit[0] - 1)];
        line += num(cx + scale * coord(first, views[v].right, false)) + "," +
                num(cy - scale * coord(first, views[v].up, false)) + " ";
        for (int st : digit) {
          const auto& seg = points[h][static_cast<std::size_t>(st - 1)];
          line += num(cx + scale * coord(seg, views[v].right, true)) + "," +
                  num(cy - scale * coord(seg, views[v].up, true)) + " ";
        }
        out << "<polyline fill=\"none\" stroke=\"" << colour
            << "\" stroke-width=\"3\" stroke-linecap=\"round\" stroke-linejoin=\"round\" points=\""
            << line << "\"/>\n";
      }
      // The palm: wrist, the digits' bases, wrist.
      std::string palm;
      for (int st : {1, 2, 5, 8, 11, 14, 1}) {
        const auto& seg = points[h][static_cast<std::size_t>(st - 1)];
        palm += num(cx + scale * coord(seg, views[v].right, false)) + "," +
                num(cy - scale * coord(seg, views[v].up, false)) + " ";
      }
      out << "<polyline fill=\"none\" stroke=\"" << colour
          << "\" stroke-width=\"1.5\" stroke-linejoin=\"round\" points=\"" << palm << "\"/>\n";
      out << "</g>\n";
    }
  }
  if (f.hands.size() > 1) {
    std::vector<std::string> labels;
    for (const auto& h : f.hands) labels.push_back(h.label);
    double x = 24;
    for (std::size_t i = 0; i < labels.size(); ++i) {
      const std::string colour = labels[i] == "mean" ? "#7f7f7f" : palette()[i % palette().size()];
      svg.line(x, f.height - 22, x + 22, f.height - 22, colour, 3);
      svg.text(x + 28, f.height - 18, labels[i], 12, "start");
      x += 40 + 8.0 * static_cast<double>(labels[i].size());
    }
  }
  return svg.finish();
}

}  // namespace

const std::vector<std::string>& palette() {
  static const std::vector<std::string> p{"#0072B2", "#E69F00", "#009E73", "#D55E00",
                                          "#CC79A7", "#56B4E9", "#F0E442", "#000000"};
  return p;
}

namespace {

constexpr FigureKind kFigureKinds[] = {FigureKind::xy, FigureKind::box, FigureKind::bar,
                                       FigureKind::heatmap, FigureKind::hand};

[[noreturn]] void unknown_kind(const Figure& f) {
  throw std::invalid_argument("figure '" + f.name + "' has no kind HandLab draws (" +
                              std::to_string(static_cast<int>(f.kind)) + ")");
}

}  // namespace

const char* to_string(FigureKind k) {
  switch (k) {
    case FigureKind::xy:
      return "xy";
    case FigureKind::box:
      return "box";
    case FigureKind::bar:
      return "bar";
    case FigureKind::heatmap:
      return "heatmap";
    case FigureKind::hand:
      return "hand";
  }
  throw std::invalid_argument("no figure kind " + std::to_string(static_cast<int>(k)));
}

std::optional<FigureKind> figure_kind_from_string(std::string_view name) {
  for (const FigureKind k : kFigureKinds)
    if (name == to_string(k)) return k;
  return std::nullopt;
}

std::string to_svg(const Figure& f) {
  switch (f.kind) {
    case FigureKind::xy:
      return xy_svg(f);
    case FigureKind::box:
      return box_svg(f);
    case FigureKind::bar:
      return bar_svg(f);
    case FigureKind::heatmap:
      return heatmap_svg(f);
    case FigureKind::hand:
      return hand_svg(f);
  }
  unknown_kind(f);
}

nlohmann::json to_json(const Figure& f) {
  const auto axis = [](const Axis& a) {
    nlohmann::json j{{"label", a.label}, {"log", a.log}};
    if (a.min) j["min"] = *a.min;
    if (a.max) j["max"] = *a.max;
    return j;
  };
  nlohmann::json series = nlohmann::json::array(), boxes = nlohmann::json::array();
  for (const auto& s : f.series) series.push_back({{"label", s.label}, {"x", s.x}, {"y", s.y}});
  for (const auto& b : f.boxes)
    boxes.push_back({{"category", b.category},
                     {"group", b.group},
                     {"low", b.low},
                     {"q1", b.q1},
                     {"median", b.median},
                     {"q3", b.q3},
                     {"high", b.high},
                     {"outliers", b.outliers},
                     {"outlier_count", b.outlier_count}});
  nlohmann::json j{
      {"name", f.name}, {"kind", to_string(f.kind)}, {"title", f.title},   {"x", axis(f.x)},
      {"y", axis(f.y)}, {"width", f.width},          {"height", f.height}, {"palette", palette()}};
  if (f.kind == FigureKind::box) {
    j["boxes"] = std::move(boxes);
  } else if (f.kind == FigureKind::heatmap) {
    j["categories"] = f.categories;
    j["rows"] = f.rows;
    j["cells"] = f.cells;
  } else if (f.kind == FigureKind::hand) {
    nlohmann::json hands = nlohmann::json::array(), bones = nlohmann::json::array();
    for (const auto& h : f.hands)
      hands.push_back({{"label", h.label}, {"posture_deg", h.posture_deg}});
    for (const auto& b : hand_bones())
      bones.push_back({{"station", b.station},
                       {"parent", b.parent},
                       {"base_cm", {b.base[0], b.base[1], b.base[2]}},
                       {"length_cm", b.length}});
    j["hands"] = std::move(hands);
    j["bones"] = std::move(bones);
  } else {
    j["series"] = std::move(series);
    if (f.kind == FigureKind::bar) j["categories"] = f.categories;
  }
  return j;
}

Box box_of(std::vector<double> v, std::string category, std::string group) {
  std::erase_if(v, [](double x) { return !std::isfinite(x); });
  Box b;
  b.category = std::move(category);
  b.group = std::move(group);
  if (v.empty()) return b;
  std::sort(v.begin(), v.end());
  const auto q = [&](double p) {
    const double pos = p * static_cast<double>(v.size() - 1);
    const auto i = static_cast<std::size_t>(pos);
    return i + 1 < v.size() ? v[i] + (pos - static_cast<double>(i)) * (v[i + 1] - v[i]) : v[i];
  };
  b.q1 = q(0.25);
  b.median = q(0.5);
  b.q3 = q(0.75);
  const double iqr = b.q3 - b.q1, lo = b.q1 - 1.5 * iqr, hi = b.q3 + 1.5 * iqr;
  b.low = *std::find_if(v.begin(), v.end(), [&](double x) { return x >= lo; });
  b.high = *std::find_if(v.rbegin(), v.rend(), [&](double x) { return x <= hi; });
  const auto first_in = std::lower_bound(v.begin(), v.end(), lo);
  const auto last_in = std::upper_bound(v.begin(), v.end(), hi);
  b.outlier_count = static_cast<std::size_t>((first_in - v.begin()) + (v.end() - last_in));
  b.outliers.assign(v.begin(), v.begin() + std::min<std::ptrdiff_t>(20, first_in - v.begin()));
  b.outliers.insert(b.outliers.end(),
                    last_in + std::max<std::ptrdiff_t>(0, (v.end() - last_in) - 20), v.end());
  return b;
}

}  // namespace handlab::api::figures
