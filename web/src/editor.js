// The model editor: CodeMirror 6 with JSON, the model format's JSON Schema (completion and hover,
// from `bondsim schema`) and bondsim's own diagnostics as the lint, the same as `bondsim check`.

import { EditorState } from "@codemirror/state";
import {
  EditorView, keymap, lineNumbers, highlightActiveLine, highlightActiveLineGutter, drawSelection,
  hoverTooltip,
} from "@codemirror/view";
import { defaultKeymap, history, historyKeymap, indentWithTab } from "@codemirror/commands";
import { json, jsonLanguage } from "@codemirror/lang-json";
import { linter, lintGutter } from "@codemirror/lint";
import { autocompletion, closeBrackets, closeBracketsKeymap, completionKeymap } from "@codemirror/autocomplete";
import { syntaxHighlighting, defaultHighlightStyle, bracketMatching, indentOnInput } from "@codemirror/language";
import { jsonCompletion, jsonSchemaHover, stateExtensions } from "codemirror-json-schema";

const SEVERITY = { error: "error", warning: "warning", note: "info" };

// Where a diagnostic's JSON value ends: a string, a number or a word from `column`.
function tokenEnd(text, start) {
  if (text[start] === '"') {
    for (let i = start + 1; i < text.length; i++) {
      if (text[i] === "\\") i++;
      else if (text[i] === '"') return i + 1;
    }
    return text.length;
  }
  const m = /^[^\s,:{}\[\]]+/.exec(text.slice(start));
  return start + (m ? m[0].length : 1);
}

// `check(text)` answers as `/api/check`; `onChecked(answer, text)` hears every answer.
export function createEditor(parent, { schema, check, onChecked }) {
  const bondsimLint = linter(
    async (view) => {
      const text = view.state.doc.toString();
      let answer;
      try {
        answer = await check(text);
      } catch (e) {
        return [{ from: 0, to: 0, severity: "error", message: String(e.message || e), source: "bondsim" }];
      }
      // A newer edit came while the server answered: its own lint will follow.
      if (view.state.doc.toString() !== text) return [];
      onChecked(answer, text);
      const doc = view.state.doc;
      return answer.diagnostics
        .filter((d) => d.line && !d.file)
        .map((d) => {
          const line = doc.line(Math.min(d.line, doc.lines));
          const from = Math.min(line.from + d.column - 1, line.to);
          const to = Math.max(from + 1, Math.min(line.from + tokenEnd(line.text, from - line.from), line.to));
          const help = d.help ? `\nhelp: ${d.help}` : "";
          return {
            from,
            to: Math.min(to, doc.length),
            severity: SEVERITY[d.severity] || "info",
            message: `${d.code}: ${d.message}${help}`,
            source: "bondsim",
          };
        });
    },
    { delay: 250 },
  );
  const view = new EditorView({
    parent,
    state: EditorState.create({
      doc: "",
      extensions: [
        lineNumbers(), highlightActiveLineGutter(), highlightActiveLine(), drawSelection(), history(),
        indentOnInput(), bracketMatching(), closeBrackets(), autocompletion(), lintGutter(),
        syntaxHighlighting(defaultHighlightStyle, { fallback: true }),
        keymap.of([...closeBracketsKeymap, ...defaultKeymap, ...historyKeymap, ...completionKeymap, indentWithTab]),
        json(),
        jsonLanguage.data.of({ autocomplete: jsonCompletion() }),
        hoverTooltip(jsonSchemaHover()),
        stateExtensions(schema),
        bondsimLint,
        EditorView.theme({ "&": { height: "100%" }, ".cm-scroller": { fontFamily: "DejaVu Sans Mono, monospace" } }),
      ],
    }),
  });
  return view;
}

export function setText(view, text) {
  view.dispatch({ changes: { from: 0, to: view.state.doc.length, insert: text } });
}
