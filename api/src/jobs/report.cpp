// The `report` job (issue 17 item 2): the paper's analysis of a study on one printable page
// (report.html, self-contained) and as report.pdf (cairo, through the figures' SVG): Figs. 9–17
// and Table 1 regenerated, each captioned with what was computed and with which settings, the
// numbers in tables, SPEC §5's RMSE beside the paper's eq. 6 reading, and the provenance of every
// input. Each analysis is the stored result of the identical request when there is one (a
// pipeline's earlier step), else it is run here.
#include <handlab/analysis/hand_model.h>
#include <handlab/api/errors.h>
#include <handlab/api/jobs.h>

#include <cmath>
#include <cstdlib>
#include <set>
#include <sstream>

namespace handlab::api {
namespace {

using nlohmann::json;

std::string esc(const std::string& s) { return figures::xml_escape(s); }

std::string fixed(double v, int digits) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(digits);
  s << v;
  return s.str();
}

// An analysis of the report: its output, or why there is none.
struct Part {
  std::string type;
  json params;
  std::optional<PriorOutput> out;
  bool stored = false;  // read from a stored result, not run here
  std::string missing;
};

// The paper's figures: which analysis draws each, by figure name (or name prefix).
struct PaperFigure {
  int number;
  const char* type;
  const char* name;
  bool prefix;
  const char* what;
};
constexpr PaperFigure kFigures[] = {
    {9, "joint-angles", "timeseries_", true,
     "Joint angles of the example trial over time, one panel per digit"},
    {10, "joint-angles", "rom_pooled", false,
     "Range of motion of each DoF, every participant and trial pooled (box plots: quartiles, "
     "whiskers at 1.5 IQR, outliers not drawn, as the paper)"},
    {11, "pca", "scree", false,
     "Explained variance of PCA on exponential maps, for postures, grasps and combined"},
    {12, "pca", "eigenposture_", true,
     "Eigenpostures: the mean posture moved along each principal component, pooled and per "
     "participant"},
    {13, "autoencoder", "rmse_vs_k", false,
     "Reconstruction error of PCA (exponential maps) and the autoencoders against k"},
    {14, "joint-ranking", "joint_importance", false,
     "Normalised joint importance (random forest, mean decrease in Gini impurity)"},
    {15, "sensor-reduction", "vaf_by_", true,
     "Training and test VAF of the network per epoch, for activation functions and for "
     "learning rates"},
    {16, "sensor-reduction", "rmse_by_combination", false,
     "Test RMSE of the top joints with each further joint, and of the layout chosen"},
    {17, "sensor-reduction", "rmse_by_movement_joint", true,
     "RMSE per movement and predicted joint, with each movement's mean, on the test and on the "
     "training rows"},
};

const Part* find_part(const std::vector<Part>& parts, const std::string& type) {
  for (const Part& p : parts)
    if (p.type == type) return &p;
  return nullptr;
}

std::string without_xml_declaration(const std::string& svg) {
  const auto at = svg.find("<svg");
  return at == std::string::npos ? svg : svg.substr(at);
}

// The paper's figure `f`: its SVGs, in name order.
std::vector<std::pair<std::string, std::string>> figure_svgs(const Part& p, const PaperFigure& f) {
  std::vector<std::pair<std::string, std::string>> out;
  if (!p.out) return out;
  for (const auto& [name, svg] : p.out->figures)
    if (f.prefix ? name.starts_with(f.name) : name == f.name) out.emplace_back(name, svg);
  return out;
}

// Parameters as "key: value" pairs, so that a caption wraps between them.
std::string settings_of(const Part& p) {
  const json params = p.out ? p.out->result.value("params", json::object()) : p.params;
  std::string out;
  for (const auto& [key, value] : params.items())
    out += (out.empty() ? "" : ", ") + key + ": " + value.dump();
  return out.empty() ? "its defaults" : out;
}

// A number attribute of an SVG's root element (its width or height), or `otherwise`.
double root_attribute(const std::string& svg, const std::string& name, double otherwise) {
  const auto root = svg.find("<svg");
  const auto end = svg.find('>', root);
  const auto at = svg.find(" " + name + "=\"", root);
  if (root == std::string::npos || at == std::string::npos || at > end) return otherwise;
  return std::strtod(svg.c_str() + at + name.size() + 3, nullptr);
}

// One PDF page (A4 at 96 dpi): lines of text ("# " starts a heading), then a figure's SVG
// scaled into the rest of the page.
std::string page_svg(const std::vector<std::string>& lines, const std::string& figure = "") {
  std::ostringstream s;
  constexpr double kWidth = 794, kHeight = 1123;
  s << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << kWidth << "\" height=\"" << kHeight
    << "\"><rect width=\"100%\" height=\"100%\" fill=\"#fff\"/>"
    << "<g font-family=\"DejaVu Sans\" font-size=\"12\" fill=\"#000\">";
  double y = 48;
  for (const auto& line : lines) {
    const bool heading = line.starts_with("# ");
    s << "<text x=\"40\" y=\"" << y << "\""
      << (heading ? " font-size=\"15\" font-weight=\"bold\"" : "") << ">"
      << esc(heading ? line.substr(2) : line) << "</text>";
    y += heading ? 24 : 17;
  }
  s << "</g>";
  if (!figure.empty())
    s << "<svg x=\"37\" y=\"" << y + 8 << "\" width=\"720\" height=\"" << kHeight - y - 56
      << "\" preserveAspectRatio=\"xMidYMin meet\" viewBox=\"0 0 "
      << root_attribute(figure, "width", 720) << ' ' << root_attribute(figure, "height", 440)
      << "\">" << without_xml_declaration(figure) << "</svg>";
  s << "</svg>";
  return s.str();
}

// Text lines wrapped at about `width` characters, for the PDF pages.
std::vector<std::string> wrap(const std::string& text, std::size_t width = 110) {
  std::vector<std::string> out;
  std::istringstream words(text);
  std::string line;
  for (std::string w; words >> w;) {
    for (; w.size() > width; w.erase(0, width)) {  // a word longer than a line is cut
      if (!line.empty()) out.push_back(line);
      line.clear();
      out.push_back(w.substr(0, width));
    }
    if (!line.empty() && line.size() + 1 + w.size() > width) {
      out.push_back(line);
      line.clear();
    }
    line += (line.empty() ? "" : " ") + w;
  }
  if (!line.empty()) out.push_back(line);
  return out;
}

// A table: HTML, and the same rows as text lines for the PDF.
struct Table {
  std::string caption;
  std::vector<std::string> head;
  std::vector<std::vector<std::string>> rows;
  std::string html() const {
    std::string h = "<table><caption>" + esc(caption) + "</caption><thead><tr>";
    for (const auto& c : head) h += "<th>" + esc(c) + "</th>";
    h += "</tr></thead><tbody>";
    for (const auto& r : rows) {
      h += "<tr>";
      for (const auto& c : r) h += "<td>" + esc(c) + "</td>";
      h += "</tr>";
    }
    return h + "</tbody></table>\n";
  }
  std::vector<std::string> lines() const {
    std::vector<std::string> out = wrap(caption);
    const auto row = [](const std::vector<std::string>& cells) {
      std::string s;
      for (const auto& c : cells) s += (s.empty() ? "" : " | ") + c;
      return s;
    };
    for (const auto& l : wrap(row(head))) out.push_back(l);
    for (const auto& r : rows)
      for (const auto& l : wrap(row(r))) out.push_back("  " + l);
    out.push_back("");
    return out;
  }
};

std::vector<Table> tables_of(const std::vector<Part>& parts) {
  std::vector<Table> out;
  if (const Part* p = find_part(parts, "pca"); p && p->out) {
    Table evr{
        "Explained variance ratio (%) of each principal component k of PCA on exponential maps "
        "(Fig. 11; not cumulative), per participant (\"all\": pooled) and group",
        {"participant", "group"},
        {}};
    Table rmse{"Reconstruction RMSE (deg) per k, PCA (Fig. 13)", {"participant", "group"}, {}};
    const auto& results = p->out->result.at("results");
    std::size_t max_k = 0;
    for (const auto& r : results) max_k = std::max(max_k, r.at("reconstruction_rmse_deg").size());
    for (std::size_t k = 1; k <= max_k; ++k) {
      evr.head.push_back("k=" + std::to_string(k));
      rmse.head.push_back("k=" + std::to_string(k));
    }
    for (const auto& r : results) {
      std::vector<std::string> e{r.at("participant"), r.at("group")}, m = e;
      const auto& ratio = r.at("explained_variance_ratio");
      for (std::size_t k = 0; k < max_k; ++k) {
        e.push_back(k < ratio.size() ? fixed(100 * ratio[k].get<double>(), 1) : "");
        const auto& err = r.at("reconstruction_rmse_deg");
        m.push_back(k < err.size() ? fixed(err[k].get<double>(), 2) : "");
      }
      evr.rows.push_back(std::move(e));
      rmse.rows.push_back(std::move(m));
    }
    out.push_back(std::move(evr));
    out.push_back(std::move(rmse));
  }
  if (const Part* p = find_part(parts, "autoencoder"); p && p->out) {
    Table t{
        "Test reconstruction RMSE (deg) of the autoencoders and of PCA on the same split "
        "(Fig. 13)",
        {"participant", "method", "k", "test RMSE (deg)"},
        {}};
    for (const char* key : {"pca", "results"})
      for (const auto& r : p->out->result.at(key))
        t.rows.push_back({r.at("participant"),
                          r.value("architecture", std::string("PCA")) + " (" +
                              r.at("representation").get<std::string>() + ")",
                          std::to_string(r.at("k").get<int>()),
                          fixed(r.at("test_rmse_deg").get<double>(), 2)});
    out.push_back(std::move(t));
  }
  if (const Part* p = find_part(parts, "joint-ranking"); p && p->out) {
    const json& r = p->out->result;
    Table t{
        "Random forest (Fig. 14): accuracy on the held-out split and in cross-validation, and "
        "the joints ranked",
        {"held-out accuracy", "cross-validation", "ranking"},
        {}};
    std::string cv = "not run";
    if (r.contains("cv"))
      cv = std::to_string(r["cv"].at("folds").get<int>()) +
           " folds: " + fixed(100 * r["cv"].at("accuracy_mean").get<double>(), 2) + " ± " +
           fixed(100 * r["cv"].at("accuracy_sd").get<double>(), 2) + " %";
    std::string ranking;
    for (const auto& j : r.at("ranking"))
      ranking += (ranking.empty() ? "" : ", ") + j.get<std::string>();
    t.rows.push_back({fixed(100 * r.at("accuracy").get<double>(), 2) + " %", cv, ranking});
    out.push_back(std::move(t));
  }
  if (const Part* p = find_part(parts, "sensor-reduction"); p && p->out) {
    const json& r = p->out->result;
    std::string joints, stations;
    for (const auto& j : r.at("input_joints"))
      joints += (joints.empty() ? "" : ", ") + j.get<std::string>();
    for (const auto& s : r.at("stations")) stations += (stations.empty() ? "" : ", ") + s.dump();
    bool shared = false;
    for (const auto& c : r.at("combinations")) shared = shared || c.value("shared", false);
    Table t{
        "Reduced sensors (Figs. 16, 17): the joints chosen, the stations they need, and how "
        "well the network predicts the others" +
            std::string(shared ? ". The best combination's stations also measured further "
                                 "joints at no cost in sensors: those joined its inputs"
                               : ""),
        {"input joints", "stations", "test RMSE (deg)", "train RMSE (deg)", "VAF (%)"},
        {{joints, stations, fixed(r.at("test_rmse_deg").get<double>(), 2),
          fixed(r.at("train_rmse_deg").get<double>(), 2),
          fixed(r.at("vaf_percent").get<double>(), 2)}}};
    if (r.contains("cv"))
      t.rows.push_back({"cross-validation",
                        std::to_string(r["cv"].at("folds").get<int>()) + " folds",
                        fixed(r["cv"].at("rmse_deg_mean").get<double>(), 2) + " ± " +
                            fixed(r["cv"].at("rmse_deg_sd").get<double>(), 2),
                        "",
                        fixed(r["cv"].at("vaf_percent_mean").get<double>(), 2) + " ± " +
                            fixed(r["cv"].at("vaf_percent_sd").get<double>(), 2)});
    out.push_back(std::move(t));
  }
  return out;
}

// Item 7: SPEC §5's RMSE beside the paper's eq. 6 (joints summed inside the root) and eq. 4's
// literal half angle.
std::string units_text(const std::vector<Part>& parts) {
  std::string t =
      "Every RMSE here is the root of the mean squared full rotation angle between measured and "
      "predicted joint orientations, over samples and joints, in degrees. Read literally, the "
      "paper's eq. 6 sums the J joints' squared errors inside the root, which gives √J times "
      "this value, and its eq. 4 measures half the rotation angle, which halves that again. The "
      "paper does not say which reading its numbers use.";
  if (const Part* p = find_part(parts, "sensor-reduction"); p && p->out) {
    const double rmse = p->out->result.at("test_rmse_deg");
    const auto joints = static_cast<double>(p->out->result.at("predicted_joints").size());
    t += " The reduced sensors' test RMSE here is " + fixed(rmse, 2) + "° over " +
         fixed(joints, 0) + " predicted joints; read as eq. 6 it is " +
         fixed(std::sqrt(joints) * rmse, 2) + "°, and with eq. 4's half angles " +
         fixed(std::sqrt(joints) * rmse / 2, 2) +
         "°. The paper reports 5.1° for its layout: compare it with these two.";
  }
  return t;
}

}  // namespace

JobOutput run_report_job(const json& given, const JobInput& input, const JobControl& control) {
  json params = job_params("report", given);
  const json& analyses = params.at("analyses");
  for (const auto& [type, p] : analyses.items()) try {
      validate_job_params(type, p);
    } catch (const InputError& e) {
      throw e.within("params", "/analyses/" + type);
    }
  std::vector<Part> parts;
  const double share = 0.9 / static_cast<double>(std::max<std::size_t>(1, analyses.size()));
  for (const char* type :
       {"joint-angles", "validation", "pca", "autoencoder", "joint-ranking", "sensor-reduction"}) {
    if (!analyses.contains(type)) continue;
    Part p{type, analyses.at(type), std::nullopt, false, ""};
    const double from = share * static_cast<double>(parts.size());
    control.progress(from, type);
    if (input.prior) p.out = input.prior(type, p.params);
    p.stored = p.out.has_value();
    if (!p.out) try {
        JobControl part = control;
        part.progress = [&](double f, const std::string& m) {
          control.progress(from + share * f, std::string(type) + ": " + m);
        };
        JobOutput o = run_job(type, p.params, input, part);
        p.out = PriorOutput{std::move(o.result), {}};
        for (const auto& f : o.figures) p.out->figures.emplace_back(f.name, figures::to_svg(f));
      } catch (const InputError& e) {
        p.missing = e.what();
      }
    parts.push_back(std::move(p));
  }

  // The study: participants, movements, trials and frames.
  std::set<std::string> participants, movements;
  std::size_t frames = 0;
  for (const auto& t : input.trials) {
    participants.insert(t.samples.id.participant);
    movements.insert(t.samples.id.movement);
    frames += static_cast<std::size_t>(t.samples.t.size());
  }
  const std::string title = params.at("title");
  const auto count = [](std::size_t n, const std::string& what) {
    return std::to_string(n) + " " + what + (n == 1 ? "" : "s");
  };
  const std::string summary = count(participants.size(), "participant") + ", " +
                              count(movements.size(), "movement") + ", " +
                              count(input.trials.size(), "trial") + ", " + count(frames, "frame") +
                              " (" + input.source + ").";

  std::string html =
      "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>" + esc(title) +
      "</title><style>body{font-family:'DejaVu Sans',sans-serif;max-width:60rem;margin:2rem auto;"
      "padding:0 1rem;color:#000;background:#fff;line-height:1.4}figure{margin:1.5rem 0;"
      "break-inside:avoid}figure svg{max-width:100%;height:auto}figcaption{font-size:.9rem}"
      "table{border-collapse:collapse;margin:1rem 0;font-size:.85rem}th,td{border:1px solid "
      "#888;padding:.2rem .4rem;text-align:left}caption{text-align:left;font-weight:bold}"
      "code{font-size:.8rem;word-break:break-all}@media print{body{margin:0;max-width:none}"
      "h2{break-before:page}}</style></head><body>\n<h1>" +
      esc(title) + "</h1>\n<p>" + esc(summary) + "</p>\n";
  std::vector<std::string> pages;
  std::vector<std::string> first{"# " + title};
  for (const auto& l : wrap(summary)) first.push_back(l);
  first.push_back("");

  // Table 1: validation on the jig.
  html += "<h2>Table 1. Static accuracy on the jig</h2>\n";
  const Part* validation = find_part(parts, "validation");
  if (validation && validation->out && !validation->out->result.at("rows").empty()) {
    Table t{
        "Table 1. Set and measured angles of the jig trials (validation; settings " +
            settings_of(*validation) + ")",
        {"participant", "movement", "trial", "DoF", "set (deg)", "measured (deg)", "error (deg)"},
        {}};
    for (const auto& r : validation->out->result.at("rows"))
      t.rows.push_back({r.value("participant", ""), r.value("movement", ""),
                        std::to_string(r.value("trial", 0)), r.value("dof", ""),
                        fixed(r.value("set_deg", 0.0), 1), fixed(r.value("measured_deg", 0.0), 2),
                        fixed(r.value("error_deg", 0.0), 2)});
    html += t.html();
    for (const auto& l : t.lines()) first.push_back(l);
  } else {
    const std::string line =
        "Table 1 needs jig (validation) trials: record the jig's fixtures as trials and give the "
        "validation analysis their set angles" +
        (validation && !validation->missing.empty() ? " (" + validation->missing + ")"
                                                    : std::string(""));
    html += "<p>" + esc(line) + "</p>\n";
    for (const auto& l : wrap(line)) first.push_back(l);
    first.push_back("");
  }

  const std::string units = units_text(parts);
  html += "<h2>Units</h2>\n<p>" + esc(units) + "</p>\n";
  first.push_back("# Units");
  for (const auto& l : wrap(units)) first.push_back(l);
  first.push_back("");

  html += "<h2>Numbers</h2>\n";
  first.push_back("# Numbers");
  for (const Table& t : tables_of(parts)) {
    html += t.html();
    for (const auto& l : t.lines()) first.push_back(l);
  }
  // The first pages: text only, as many as it takes.
  constexpr std::size_t kLinesPerPage = 58;
  for (std::size_t at = 0; at < first.size(); at += kLinesPerPage)
    pages.push_back(page_svg(std::vector<std::string>(
        first.begin() + static_cast<std::ptrdiff_t>(at),
        first.begin() + static_cast<std::ptrdiff_t>(std::min(first.size(), at + kLinesPerPage)))));

  html += "<h2>Figures</h2>\n";
  json drawn = json::array();
  for (const PaperFigure& f : kFigures) {
    const Part* p = find_part(parts, f.type);
    const std::string caption_head = "Fig. " + std::to_string(f.number) + ". " + f.what + ".";
    const std::vector<std::pair<std::string, std::string>> svgs =
        p ? figure_svgs(*p, f) : std::vector<std::pair<std::string, std::string>>{};
    if (svgs.empty()) {
      const std::string why = !p ? "the report's analyses leave out " + std::string(f.type)
                              : !p->missing.empty() ? p->missing
                                                    : "the analysis drew no such figure";
      html += "<p id=\"fig" + std::to_string(f.number) + "\">" + esc(caption_head) +
              " Not drawn: " + esc(why) + "</p>\n";
      continue;
    }
    const std::string settings = "Computed by " + std::string(f.type) +
                                 (p->stored ? " (stored result)" : "") + " with " +
                                 settings_of(*p) + ".";
    html += "<figure id=\"fig" + std::to_string(f.number) + "\">";
    for (std::size_t i = 0; i < svgs.size(); ++i) {
      html += without_xml_declaration(svgs[i].second) + "\n";
      std::vector<std::string> lines{"# " + caption_head};
      if (svgs.size() > 1)
        lines.push_back("Panel " + std::to_string(i + 1) + " of " + std::to_string(svgs.size()) +
                        ": " + svgs[i].first);
      for (const auto& l : wrap(settings)) lines.push_back(l);
      pages.push_back(page_svg(lines, svgs[i].second));
    }
    html += "<figcaption><b>" + esc(caption_head) + "</b> " + esc(settings) +
            "</figcaption></figure>\n";
    drawn.push_back({{"figure", f.number}, {"panels", svgs.size()}, {"analysis", f.type}});
  }

  // Provenance: the inputs, and each analysis's own.
  html += "<h2>Provenance</h2>\n<ul>";
  json sources = json::array();
  for (const Part& p : parts) {
    json j{{"analysis", p.type},
           {"params", p.out ? p.out->result.value("params", p.params) : p.params}};
    if (p.out && p.out->result.contains("provenance"))
      j["provenance"] = p.out->result["provenance"];
    j["source"] = p.stored ? "stored result" : p.missing.empty() ? "run by the report" : "not run";
    if (!p.missing.empty()) j["missing"] = p.missing;
    html += "<li><b>" + esc(p.type) + "</b>: " + esc(j["source"].get<std::string>()) +
            (p.missing.empty() ? "" : " (" + esc(p.missing) + ")") + "<br><code>" +
            esc(j.value("provenance", json::object()).dump()) + "</code></li>";
    sources.push_back(std::move(j));
  }
  html += "</ul>\n<p>Input trials (participant/movement/trial, frames):</p><p><code>";
  for (const auto& t : input.trials)
    html += esc(t.samples.id.participant + "/" + t.samples.id.movement + "/" +
                std::to_string(t.samples.id.trial) + " " + std::to_string(t.samples.t.size())) +
            "; ";
  html += "</code></p>\n</body></html>\n";

  control.progress(0.95, "the PDF");
  JobOutput out;
  out.documents.push_back({"report.html", "text/html; charset=utf-8", std::move(html)});
  out.documents.push_back({"report.pdf", "application/pdf", figures::svg_pages_to_pdf(pages)});
  json warnings = json::array();  // what the report could not show, also said in it
  for (const Part& p : parts)
    if (!p.missing.empty()) warnings.push_back(p.type + " was not run: " + p.missing);
  out.result = {{"job", "report"},
                {"warnings", std::move(warnings)},
                {"params", params},
                {"documents", {"report.html", "report.pdf"}},
                {"figures_drawn", std::move(drawn)},
                {"pages", pages.size()},
                {"analyses", std::move(sources)}};
  control.progress(1.0, "done");
  return out;
}

}  // namespace handlab::api
