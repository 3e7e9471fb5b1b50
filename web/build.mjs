// Bundles the workbench's page (src/) into ../assets/web/app.js and app.css, which bondsim
// compiles in (src/serve/assets.rs). Run by `make web`; the bundle is committed.
import * as esbuild from "esbuild";

const stub = new URL("./src/stubs.js", import.meta.url).pathname;
await esbuild.build({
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
