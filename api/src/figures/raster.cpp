// SVG → PNG and PDF with librsvg and cairo (Debian's librsvg2-dev).
#include <cairo-pdf.h>
#include <cairo.h>
#include <handlab/api/figures/figure.h>
#include <librsvg/rsvg.h>

#include <memory>
#include <stdexcept>

namespace handlab::api::figures {
namespace {

struct Handle {
  RsvgHandle* h = nullptr;
  double width = 0, height = 0;
  explicit Handle(const std::string& svg) {
    GError* error = nullptr;
    h = rsvg_handle_new_from_data(reinterpret_cast<const guint8*>(svg.data()), svg.size(), &error);
    if (!h) {
      const std::string why = error ? error->message : "unknown error";
      if (error) g_error_free(error);
      throw std::runtime_error("the SVG does not parse: " + why);
    }
    gboolean has_w = false, has_h = false, has_box = false;
    RsvgLength w{}, hh{};
    RsvgRectangle box{};
    rsvg_handle_get_intrinsic_dimensions(h, &has_w, &w, &has_h, &hh, &has_box, &box);
    width = has_w ? w.length : box.width;
    height = has_h ? hh.length : box.height;
    if (!(width > 0 && height > 0)) throw std::runtime_error("the SVG has no size");
  }
  ~Handle() { g_object_unref(h); }
  // Drawn into width·k × height·k units of cr.
  void render(cairo_t* cr, double k = 1.0) const {
    GError* error = nullptr;
    const RsvgRectangle viewport{0, 0, width * k, height * k};
    if (!rsvg_handle_render_document(h, cr, &viewport, &error)) {
      const std::string why = error ? error->message : "unknown error";
      if (error) g_error_free(error);
      throw std::runtime_error("the SVG does not render: " + why);
    }
  }
};

cairo_status_t append(void* out, const unsigned char* data, unsigned int n) {
  static_cast<std::string*>(out)->append(reinterpret_cast<const char*>(data), n);
  return CAIRO_STATUS_SUCCESS;
}

}  // namespace

std::string svg_to_png(const std::string& svg, double scale) {
  const Handle h(svg);
  const std::unique_ptr<cairo_surface_t, void (*)(cairo_surface_t*)> surface(
      cairo_image_surface_create(CAIRO_FORMAT_ARGB32, static_cast<int>(h.width * scale + 0.5),
                                 static_cast<int>(h.height * scale + 0.5)),
      cairo_surface_destroy);
  const std::unique_ptr<cairo_t, void (*)(cairo_t*)> cr(cairo_create(surface.get()), cairo_destroy);
  cairo_scale(cr.get(), scale, scale);
  h.render(cr.get());
  std::string png;
  if (cairo_surface_write_to_png_stream(surface.get(), append, &png) != CAIRO_STATUS_SUCCESS)
    throw std::runtime_error("PNG encoding failed");
  return png;
}

std::string svg_to_pdf(const std::string& svg) { return svg_pages_to_pdf({svg}); }

std::string svg_pages_to_pdf(const std::vector<std::string>& pages) {
  if (pages.empty()) throw std::invalid_argument("a PDF needs a page");
  std::string pdf;
  {
    // An SVG's px are CSS pixels (1/96 in), a PDF's units points (1/72 in): an A4 page of
    // 794 × 1123 px prints on A4.
    constexpr double kPointsPerPx = 72.0 / 96.0;
    const Handle first(pages.front());
    const std::unique_ptr<cairo_surface_t, void (*)(cairo_surface_t*)> surface(
        cairo_pdf_surface_create_for_stream(append, &pdf, first.width * kPointsPerPx,
                                            first.height * kPointsPerPx),
        cairo_surface_destroy);
    // No clock in the file: the same pages give the same bytes (a result's time is in its
    // provenance). cairo would write the time of drawing.
    cairo_pdf_surface_set_metadata(surface.get(), CAIRO_PDF_METADATA_CREATE_DATE,
                                   "1970-01-01T00:00:00Z");
    const std::unique_ptr<cairo_t, void (*)(cairo_t*)> cr(cairo_create(surface.get()),
                                                          cairo_destroy);
    for (const auto& page : pages) {
      const Handle h(page);
      cairo_pdf_surface_set_size(surface.get(), h.width * kPointsPerPx, h.height * kPointsPerPx);
      h.render(cr.get(), kPointsPerPx);
      cairo_show_page(cr.get());
    }
    cairo_surface_finish(surface.get());
  }
  return pdf;
}

}  // namespace handlab::api::figures
