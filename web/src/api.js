// The workbench's server (src/serve/api/). Every POST is JSON: the server refuses others,
// so that no page of another site can post to it.

async function answer(res) {
  const type = res.headers.get("Content-Type") || "";
  const body = type.startsWith("application/json") ? await res.json() : await res.text();
  if (!res.ok) {
    const message = typeof body === "string" ? body : body.error || JSON.stringify(body);
    const e = new Error(message);
    e.status = res.status;
    e.body = body;
    throw e;
  }
  return body;
}

export async function get(path) {
  return answer(await fetch(path));
}

export async function post(path, body) {
  const text = typeof body === "string" ? body : JSON.stringify(body);
  return answer(
    await fetch(path, { method: "POST", headers: { "Content-Type": "application/json" }, body: text }),
  );
}

const q = (file) => (file ? `file=${encodeURIComponent(file)}` : "");

export const files = () => get("/api/files");
export const model = (file) => get(`/api/model?${q(file)}`);
export const schema = () => get("/api/schema");
export const check = (text, file) => post(`/api/check?${q(file)}`, text);
export const draw = (text, file, view, variant) =>
  post(`/api/draw?view=${view}&grouped=1&${q(file)}${variant ? `&variant=${encodeURIComponent(variant)}` : ""}`, text);
export const equations = (text, file, reduced) => post(`/api/equations?reduced=${reduced ? 1 : 0}&${q(file)}`, text);
export const save = (file, text) => post("/api/save", { file, text });
export const startRun = (body) => post("/api/run", body);
export const cancelRun = (id) => post(`/api/run/${id}/cancel`, {});
export const runResult = (id) => get(`/api/run/${id}`);
