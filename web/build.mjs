// Bundles the workbench's page (src/) into ../assets/web/app.js and app.css, which bondsim
// compiles in (src/serve/assets.rs). Run by `make web`; the bundle is committed.
import * as esbuild from "esbuild";
import * as fs from "node:fs";
import * as path from "node:path";

const stub = new URL("./src/stubs.js", import.meta.url).pathname;
const result = await esbuild.build({
  metafile: true,
  entryPoints: ["src/main.js"],
  bundle: true,
  format: "iife",
  minify: true,
  target: "es2020",
  outfile: "../assets/web/app.js",
  legalComments: "linked",
  logLevel: "info",
  // codemirror-json-schema highlights code inside its hover texts with shiki: not needed here.
  alias: {
    "shiki/core": stub,
    "@shikijs/markdown-it/core": stub,
    "shiki/themes/vitesse-light.mjs": stub,
    "shiki/themes/vitesse-dark.mjs": stub,
    "shiki/langs/javascript.mjs": stub,
  },
});

// The licences of every npm package whose code is in the bundle, beside it: the packages are
// read off the bundle's own inputs, so the list is what ships, no more and no less.
const packages = new Map();
for (const input of Object.keys(result.metafile.inputs)) {
  const m = input.match(/node_modules\/((?:@[^/]+\/)?[^/]+)\//);
  if (m) packages.set(m[1], path.join("node_modules", m[1]));
}
let text = "Third-party code in app.js, bundled from the npm registry by web/build.mjs.\n";
for (const [name, dir] of [...packages].sort()) {
  const meta = JSON.parse(fs.readFileSync(path.join(dir, "package.json"), "utf8"));
  const file = fs.readdirSync(dir).find((f) => /^(licen[cs]e|copying)/i.test(f));
  text += `\n==== ${name} ${meta.version} (${meta.license ?? "see below"}) ====\n`;
  text += file ? fs.readFileSync(path.join(dir, file), "utf8").trim() + "\n" : "(no licence file in the package)\n";
}
fs.writeFileSync("../assets/web/THIRD_PARTY_LICENSES.txt", text);
