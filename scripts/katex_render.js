// Render TeX to HTML with KaTeX at book-build time (no math JavaScript runs in the reader's browser).
//
// Usage: node scripts/katex_render.js PATH_TO_KATEX_PACKAGE < items.json > rendered.json
// items.json is a list of {"tex": "...", "display": true|false, "where": "page"}; the output is a
// list of the same length with {"html": "..."} or {"error": "..."} per item, so the Python side
// can report every bad expression with the page it came from.
"use strict";
const katex = require(process.argv[2]);

let input = "";
process.stdin.setEncoding("utf8");
process.stdin.on("data", (chunk) => { input += chunk; });
process.stdin.on("end", () => {
  const items = JSON.parse(input);
  const out = items.map((item) => {
    try {
      const html = katex.renderToString(item.tex, {
        displayMode: item.display,
        throwOnError: true,
        output: "htmlAndMathml", // MathML for screen readers, HTML for the eye
        strict: "error",
        trust: false,
      });
      return { html };
    } catch (err) {
      return { error: String(err.message || err) };
    }
  });
  process.stdout.write(JSON.stringify(out));
});
