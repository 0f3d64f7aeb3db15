// Pieces of the self-contained HTML pages (the evaluation report, the profile page): escaping,
// axis ticks, SVG elements and the shared style sheet.
#pragma once

#include <string>
#include <string_view>

namespace cow::html {

// Text for HTML content and attribute values.
std::string escape(std::string_view text);
// A round tick step (1, 2 or 5 x 10^k) giving at most about `ticks` intervals up to `max`.
double niceStep(double max, int ticks);
// A tick label: integers plainly, otherwise the fewest decimals (up to 2) that show the value.
std::string num(double v);
// A coordinate, to a tenth of a pixel.
std::string px(double v);

// <text> at (x, y) anchored start, middle or end, with an optional class.
std::string svgText(double x, double y, std::string_view text, const char* anchor,
                    const char* cls = "");
std::string svgLine(double x1, double y1, double x2, double y2, const char* cls);
// An <svg class="chart"> of the size, its title centred at the top (close it with </svg>).
std::string svgOpen(double width, double height, std::string_view title);

// The pages' CSS (body, headings, tables, chart classes).
extern const char* const kStyle;

}  // namespace cow::html
