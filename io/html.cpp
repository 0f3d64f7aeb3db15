#include "io/html.hpp"

#include <cmath>

#include "io/summary.hpp"

namespace cow::html {

std::string escape(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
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
      case '\'':
        out += "&#39;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

double niceStep(double max, int ticks) {
  if (!(max > 0)) return 1;
  const double raw = max / ticks;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * p >= raw) return m * p;
  return 10 * p;
}

std::string num(double v) {
  if (std::abs(v - std::round(v)) < 1e-9) return formatFixed(std::round(v), 0);
  if (std::abs(v * 10 - std::round(v * 10)) < 1e-6) return formatFixed(v, 1);
  return formatFixed(v, 2);
}

std::string px(double v) { return formatFixed(v, 1); }

std::string svgText(double x, double y, std::string_view text, const char* anchor,
                    const char* cls) {
  return "<text x=\"" + px(x) + "\" y=\"" + px(y) + "\" text-anchor=\"" + anchor + "\"" +
         (cls[0] != '\0' ? std::string(" class=\"") + cls + "\"" : std::string()) + ">" +
         escape(text) + "</text>";
}

std::string svgLine(double x1, double y1, double x2, double y2, const char* cls) {
  return "<line x1=\"" + px(x1) + "\" y1=\"" + px(y1) + "\" x2=\"" + px(x2) + "\" y2=\"" + px(y2) +
         "\" class=\"" + cls + "\"/>";
}

std::string svgOpen(double width, double height, std::string_view title) {
  return "<svg class=\"chart\" width=\"" + px(width) + "\" height=\"" + px(height) +
         "\" viewBox=\"0 0 " + px(width) + " " + px(height) + "\" role=\"img\" aria-label=\"" +
         escape(title) + "\">" + svgText(width / 2, 18, title, "middle", "title");
}

const char* const kStyle = R"(
body{font:14px/1.45 "DejaVu Sans",Arial,sans-serif;color:#1d2433;margin:0;background:#f4f6f9}
main{max-width:1220px;margin:0 auto;padding:20px 28px 40px}
h1{font-size:24px;margin:8px 0 4px}
h2{font-size:19px;margin:30px 0 8px;border-bottom:2px solid #2f6db5;padding-bottom:4px}
h3{font-size:15px;margin:18px 0 6px}p.note{color:#5a6474;margin:4px 0 10px}
section.run{background:#fff;border:1px solid #d8dde6;border-radius:6px;padding:4px 18px 16px;
  margin-top:22px}
table{border-collapse:collapse;margin:6px 0 12px;background:#fff}
th,td{border:1px solid #d8dde6;padding:3px 8px;font-variant-numeric:tabular-nums;white-space:nowrap}
table.config td{white-space:normal;word-break:break-all}
table.failures td.text{white-space:normal}
thead th{background:#e9eef6;font-weight:600;font-size:13px;white-space:normal}td{text-align:right}
tbody th{text-align:left;font-weight:normal}td.text{text-align:left}
table.config td{text-align:left}table.config th{text-align:left;background:#f3f5f9;font-weight:600}
.charts{display:flex;flex-wrap:wrap;gap:10px;align-items:flex-start}
svg.chart{background:#fff;border:1px solid #e1e5ec;border-radius:4px}
svg text{font:12px "DejaVu Sans",Arial,sans-serif;fill:#1d2433}
svg text.title{font-weight:bold;font-size:13px}
svg text.tick{fill:#5a6474;font-size:11px}svg text.value{font-size:11px}
svg .grid{stroke:#e6e9ef}svg .axis{stroke:#5a6474}svg .bar{fill:#2f6db5}svg .bar-ok{fill:#3c9a5f}
svg .diagonal{stroke:#aab2bf;stroke-dasharray:4 4}svg .point{fill:#d9692b}
svg .point.s1{fill:#2f6db5}svg .point.s2{fill:#3c9a5f}svg .point.s3{fill:#8a4fb0}
svg .point.s4{fill:#b8a02a}svg .point.s5{fill:#4d5566}
svg .path-true{stroke:#3ca028;fill:none;stroke-width:1.2}
svg .path-dead-reckoned{stroke:#d7282a;fill:none;stroke-width:2}
svg .path-corrected{stroke:#1e6ec8;fill:none;stroke-width:2}
svg .key-true{fill:#3ca028}svg .key-dead-reckoned{fill:#d7282a}svg .key-corrected{fill:#1e6ec8}
img.map{border:1px solid #e1e5ec;border-radius:4px;max-width:100%}
.videos{display:flex;flex-wrap:wrap;gap:10px}
.videos a{display:block;text-align:center;font-size:12px}
.videos img{display:block;width:224px;border:1px solid #d8dde6}
)";

}  // namespace cow::html
