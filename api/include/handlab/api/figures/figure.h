#pragma once
// Figures: one model (data + styling) that renders to SVG on the server, to PNG and PDF through
// librsvg + cairo, and to JSON for the browser to draw the same thing.
#include <array>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace handlab::api::figures {

// What a figure draws: xy (lines and points over a numeric or log axis), box (box plots over
// categories), bar (bars over categories, a series' bars side by side), heatmap (a value per
// row × category, coloured and written in its cell) and hand (the 21-DoF skeleton of SPEC §1
// seen from the dorsal and the radial side, postures overlaid).
enum class FigureKind { xy, box, bar, heatmap, hand };
// The kind's name in a figure's JSON ("xy", "box", "bar", "heatmap", "hand"). Throws
// std::invalid_argument for a value that is none of the enum's.
const char* to_string(FigureKind k);
// The kind of that name; nullopt for any other name (an unknown kind is refused, never drawn as
// another).
std::optional<FigureKind> figure_kind_from_string(std::string_view name);

enum class Mark { line, points, line_points };

struct Series {
  std::string label;
  std::vector<double> x, y;
  Mark mark = Mark::line_points;
};

// One box: whiskers at the most extreme data within 1.5 IQR of the quartiles, outliers beyond.
struct Box {
  std::string category;  // e.g. a DoF name
  std::string group;     // e.g. a participant; boxes of a category sit side by side by group
  double low = 0, q1 = 0, median = 0, q3 = 0, high = 0;
  std::vector<double> outliers;  // at most the 20 most extreme on each side
  std::size_t outlier_count = 0;
};

// A posture to draw: the 21 display DoF in degrees (SPEC §1), e.g. an eigenposture.
struct Hand {
  std::string label;
  std::array<double, 21> posture_deg{};
};

// Nominal bone geometry of the drawing (cm, fingers along +X, thumb side +Y): per station, the
// joint it hangs from and its length. Shared with the browser through to_json.
struct Bone {
  int station;     // the segment (SPEC §1 station number)
  int parent;      // the station it hangs from (0: the REF segment's origin)
  double base[3];  // offset from the parent's end (or from REF's origin), cm
  double length;   // along the segment's +X, cm
};
const std::vector<Bone>& hand_bones();
// A hand's size as anthropometry measures it: length from the wrist crease to the middle
// fingertip, breadth across the metacarpal heads. The nominal bones are a 19.2 cm hand (9.0 cm
// to the middle knuckle, then 5.0 + 3.0 + 2.2) 8.0 cm broad (5.6 cm between the index and little
// knuckles' centres, and 1.2 cm of bone and skin beyond each).
struct HandSize {
  double length_cm = 19.2;
  double breadth_cm = 8.0;
};
// Joint positions (cm) of a posture: per station, the segment's start and end, REF at origin;
// lengths along the hand scaled to `size`'s length, offsets across it to its breadth.
std::vector<std::array<double, 6>> hand_points(const std::array<double, 21>& posture_deg,
                                               HandSize size = {});

struct Axis {
  std::string label;  // with its unit, e.g. "angle (deg)"
  std::optional<double> min, max;
  bool log = false;
  bool integer_ticks = false;  // e.g. component numbers
};

struct Figure {
  std::string name;  // file stem, e.g. "scree"
  FigureKind kind = FigureKind::xy;
  std::string title;
  Axis x, y;
  std::vector<Series> series;              // xy; bar: y per category (x unused)
  std::vector<Box> boxes;                  // box
  std::vector<std::string> categories;     // bar and heatmap: along x
  std::vector<std::string> rows;           // heatmap: along y, top down
  std::vector<std::vector<double>> cells;  // heatmap: cells[row][category]
  std::vector<Hand> hands;                 // hand
  double width = 720, height = 440;
};

// The Okabe–Ito palette (colour-blind safe), in series order.
const std::vector<std::string>& palette();

// The figure as the browser draws it, its kind by name. Throws std::invalid_argument for a kind
// that is none of FigureKind's (as to_svg).
nlohmann::json to_json(const Figure& f);
// Text for XML and HTML: & < > " escaped.
std::string xml_escape(const std::string& s);
// Throws std::invalid_argument for a kind that is none of FigureKind's.
std::string to_svg(const Figure& f);
// Rasterised at `scale` × the SVG's size (librsvg + cairo). Throws std::runtime_error when the
// SVG does not parse.
std::string svg_to_png(const std::string& svg, double scale = 2.0);
// PDFs hold no time of drawing: the same SVG gives the same bytes.
std::string svg_to_pdf(const std::string& svg);
// One PDF of several pages, each an SVG at its own size (a report).
std::string svg_pages_to_pdf(const std::vector<std::string>& pages);

// Quartiles (linear interpolation, as numpy's default) and Tukey whiskers of `values`.
Box box_of(std::vector<double> values, std::string category, std::string group);

}  // namespace handlab::api::figures
