// The figure module: SVG that a real parser (librsvg's) accepts, with the series drawn as asked;
// PNG and PDF from it; box-plot statistics as numpy computes them.
#include <gtest/gtest.h>
#include <handlab/api/figures/figure.h>

#include <chrono>
#include <cstdio>
#include <set>
#include <thread>

namespace handlab::api::figures {
namespace {

int count(const std::string& text, const std::string& what) {
  int n = 0;
  for (auto at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

std::uint32_t be32(const std::string& s, std::size_t at) {
  return static_cast<std::uint32_t>(static_cast<unsigned char>(s[at])) << 24 |
         static_cast<std::uint32_t>(static_cast<unsigned char>(s[at + 1])) << 16 |
         static_cast<std::uint32_t>(static_cast<unsigned char>(s[at + 2])) << 8 |
         static_cast<std::uint32_t>(static_cast<unsigned char>(s[at + 3]));
}

Figure two_series() {
  Figure f;
  f.name = "t";
  f.title = "Errors <&> \"quotes\"";  // must be escaped
  f.x = {"k", std::nullopt, std::nullopt, false, true};
  f.y = {"RMSE (deg)", std::nullopt, std::nullopt, true, false};
  f.series.push_back({"a", {1, 2, 3}, {10, 1, 0.1}, Mark::line_points});
  f.series.push_back(
      {"b & c", {1, 2, 3, 4}, {5, 0.5, 0.05, -1}, Mark::line});  // −1: off a log axis
  return f;
}

TEST(Figures, SvgParsesAndDrawsEverySeries) {
  const Figure f = two_series();
  const std::string svg = to_svg(f);
  EXPECT_EQ(count(svg, "<g class=\"series\""), 2);
  EXPECT_NE(svg.find("data-label=\"b &amp; c\" data-points=\"4\""), std::string::npos);
  EXPECT_NE(svg.find("Errors &lt;&amp;&gt; &quot;quotes&quot;"), std::string::npos);
  EXPECT_EQ(count(svg, "<circle"), 3);  // points of the first series only
  EXPECT_EQ(count(svg, "<polyline"), 2);
  const std::string png = svg_to_png(svg, 2.0);  // librsvg parses the XML or throws
  ASSERT_GT(png.size(), 24u);
  EXPECT_EQ(png.substr(1, 3), "PNG");
  EXPECT_EQ(be32(png, 16), static_cast<std::uint32_t>(f.width * 2));
  EXPECT_EQ(be32(png, 20), static_cast<std::uint32_t>(f.height * 2));
  const std::string pdf = svg_to_pdf(svg);
  EXPECT_EQ(pdf.substr(0, 5), "%PDF-");
  // No clock in the bytes: drawn again a second later, the file is the same (cairo writes the
  // time of drawing, to the second, unless told otherwise).
  std::this_thread::sleep_for(std::chrono::milliseconds(1100));
  EXPECT_EQ(svg_to_pdf(svg), pdf);
  // CSS pixels to points: a page of 794 × 1123 px (A4 at 96 dpi) is A4 (595 × 842 pt).
  const std::string a4 = svg_pages_to_pdf(
      {"<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"794\" height=\"1123\"><rect "
       "width=\"10\" height=\"10\"/></svg>"});
  EXPECT_NE(a4.find("/MediaBox [ 0 0 595.5 842.25 ]"), std::string::npos);
  EXPECT_THROW(svg_to_png("<svg><g></svg>"), std::runtime_error);  // not well-formed

  const nlohmann::json j = to_json(f);
  EXPECT_EQ(j.at("series").size(), 2u);
  EXPECT_EQ(j.at("series")[1].at("y")[3], -1);
  EXPECT_EQ(j.at("palette")[0], palette()[0]);
}

// Long category labels (Fig. 16's joint combinations) slant at −45° from under each bar: the
// figure keeps room for them to the left and below, above the axis title.
TEST(Figures, SlantedCategoryLabelsStayInsideTheFigure) {
  Figure f;
  f.name = "bars";
  f.kind = FigureKind::bar;
  f.width = 900;
  f.height = 520;
  f.x = {"input joints", std::nullopt, std::nullopt, false, false};
  f.y = {"test RMSE (deg)", 0.0, std::nullopt, false, false};
  Series s{"test RMSE", {}, {}, Mark::points};
  for (int c = 0; c < 11; ++c) {
    f.categories.push_back("L_MCP+T_CMC+I_MCP+R_MCP+M_MCP+J" + std::to_string(c));
    s.y.push_back(3.0 + c);
  }
  f.series.push_back(s);
  const std::string svg = to_svg(f);
  const double reach = 0.71 * 6.6 * static_cast<double>(f.categories[0].size());  // at −45°
  const auto at = svg.find("rotate(-45 ");
  ASSERT_NE(at, std::string::npos);
  double x = 0, y = 0;
  ASSERT_EQ(std::sscanf(svg.c_str() + at, "rotate(-45 %lf %lf)", &x, &y), 2);
  EXPECT_GE(x - reach, 0.0);              // the first label's start is inside, on the left
  EXPECT_LE(y + reach, f.height - 28.0);  // and above the axis title
  EXPECT_NO_THROW(svg_to_png(svg, 1.0));
}

// Issue 19: a figure's kind is a FigureKind, named once at the JSON edge; every kind is drawn
// as itself, and a value that is no kind is refused, not drawn as an xy plot.
TEST(Figures, EachKindHasOneNameAndAnUnknownKindIsRefused) {
  Figure f;
  f.name = "k";
  f.series.push_back({"a", {1, 2}, {3, 4}, Mark::line_points});
  f.categories = {"c1", "c2"};
  f.rows = {"r1"};
  f.cells = {{1.0, 2.0}};
  f.boxes = {box_of({1, 2, 3}, "c1", "")};
  f.hands = {{"mean", {}}};
  // The header's names, and an element that only that kind's drawing has.
  const std::pair<const char*, const char*> kinds[] = {{"xy", "<polyline"},
                                                       {"box", "<g class=\"box\""},
                                                       {"bar", "data-category=\"c2\""},
                                                       {"heatmap", "data-row=\"r1\""},
                                                       {"hand", "<g class=\"hand\""}};
  std::set<std::string> drawings;
  for (const auto& [name, mark] : kinds) {
    const auto kind = figure_kind_from_string(name);
    ASSERT_TRUE(kind) << name;
    EXPECT_EQ(std::string(to_string(*kind)), name);
    f.kind = *kind;
    EXPECT_EQ(to_json(f).at("kind"), name);
    const std::string svg = to_svg(f);
    EXPECT_NE(svg.find(mark), std::string::npos) << name;
    drawings.insert(svg);
  }
  EXPECT_EQ(drawings.size(), std::size(kinds));  // no two kinds drawn alike
  for (const char* unknown : {"", "XY", "scatter", "box ", "heat map"})
    EXPECT_FALSE(figure_kind_from_string(unknown)) << unknown;
  f.kind = static_cast<FigureKind>(17);  // e.g. a kind added to the enum and not drawn
  EXPECT_THROW(to_svg(f), std::invalid_argument);
  EXPECT_THROW(to_json(f), std::invalid_argument);
  EXPECT_THROW(to_string(f.kind), std::invalid_argument);
}

TEST(Figures, BoxStatisticsAreNumpysQuartilesWithTukeyWhiskers) {
  // numpy.percentile(v, [25, 50, 75]) of 1..9, 100 is 3.25, 5.5, 7.75; 1.5 IQR reaches 14.5.
  const Box b = box_of({9, 1, 2, 3, 4, 5, 6, 7, 8, 100}, "T_MCP_flexion", "P01");
  EXPECT_DOUBLE_EQ(b.q1, 3.25);
  EXPECT_DOUBLE_EQ(b.median, 5.5);
  EXPECT_DOUBLE_EQ(b.q3, 7.75);
  EXPECT_EQ(b.low, 1);
  EXPECT_EQ(b.high, 9);
  EXPECT_EQ(b.outliers, std::vector<double>{100});
  EXPECT_EQ(b.outlier_count, 1u);
  std::vector<double> many(1000, 0.0);
  for (int i = 0; i < 100; ++i) many.push_back(50.0 + i);  // 100 far above
  const Box capped = box_of(many, "x", "y");
  EXPECT_EQ(capped.outlier_count, 100u);
  ASSERT_EQ(capped.outliers.size(), 20u);  // the most extreme
  EXPECT_EQ(capped.outliers.back(), 149.0);

  Figure f;
  f.kind = FigureKind::box;
  f.name = "rom";
  f.boxes = {b, box_of({1, 2, 3}, "T_MCP_flexion", "P02"), box_of({4, 5}, "T_IP_flexion", "P01")};
  const std::string svg = to_svg(f);
  EXPECT_EQ(count(svg, "<g class=\"box\""), 3);
  EXPECT_NO_THROW(svg_to_png(svg, 1.0));
}

TEST(Figures, TheHandDrawingFollowsTheModelsAxes) {
  // Flat hand: every digit straight along +X from its base (SPEC §1: fingers along +X).
  const auto flat = hand_points({});
  const auto& index_pp = flat[4];
  EXPECT_NEAR(index_pp[3] - index_pp[0], 4.6, 1e-12);
  EXPECT_NEAR(index_pp[5], 0.0, 1e-12);
  // I_MCP flexed 90° (display DoF J6): flexion is towards the palm, which faces −Z.
  std::array<double, 21> fist{};
  fist[5] = 90;
  const auto bent = hand_points(fist);
  EXPECT_NEAR(bent[4][3], bent[4][0], 1e-9);
  EXPECT_NEAR(bent[4][5] - bent[4][2], -4.6, 1e-9);
  EXPECT_NEAR(bent[5][0], bent[4][3], 1e-9);  // the next phalanx starts at its end

  Figure f;
  f.kind = FigureKind::hand;
  f.name = "pose";
  f.hands = {{"mean", {}}, {"+c·σ", fist}, {"−c·σ", {}}};
  const std::string svg = to_svg(f);
  EXPECT_EQ(count(svg, "<g class=\"hand\""), 6);  // 3 hands × (dorsal, radial)
  EXPECT_NO_THROW(svg_to_png(svg, 1.0));
  const auto j = to_json(f);
  EXPECT_EQ(j.at("hands")[1].at("posture_deg")[5], 90);
  EXPECT_EQ(j.at("bones").size(), 16u);
}

// Issue 15 item 2: the hand is drawn at the participant's size. Length is the wrist to the
// middle fingertip, breadth across the metacarpal heads (HandSize); each scales its own axis.
TEST(Figures, TheHandIsDrawnAtTheParticipantsLengthAndBreadth) {
  const auto nominal = hand_points({});
  EXPECT_NEAR(nominal[9][3], 19.2, 1e-12);  // M_DP's end: the middle fingertip
  const auto knuckles = [](const std::vector<std::array<double, 6>>& p) {
    return p[4][1] - p[13][1];  // index to little knuckle, across the hand
  };
  EXPECT_NEAR(knuckles(nominal), 5.6, 1e-12);
  const auto small = hand_points({}, {17.28, 7.2});  // 0.9 of the nominal length and breadth
  EXPECT_NEAR(small[9][3], 17.28, 1e-12);
  EXPECT_NEAR(knuckles(small), 5.04, 1e-12);
  const auto broad = hand_points({}, {19.2, 10.0});  // as long, broader
  EXPECT_NEAR(broad[9][3], 19.2, 1e-12);
  EXPECT_NEAR(knuckles(broad), 7.0, 1e-12);
  // Bent, the segments keep their scaled lengths.
  std::array<double, 21> fist{};
  fist[5] = 90;
  const auto bent = hand_points(fist, {17.28, 7.2});
  EXPECT_NEAR(bent[4][5] - bent[4][2], -4.6 * 0.9, 1e-9);
}

}  // namespace
}  // namespace handlab::api::figures
