// Stand-ins for what codemirror-json-schema imports but the workbench does not use: syntax
// highlighting of code inside hover texts (shiki, 300 kB) and its YAML and JSON5 modes.
export const fromHighlighter = () => () => {};
export const createHighlighterCore = async () => ({});
export default {};
