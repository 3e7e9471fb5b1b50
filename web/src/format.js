// Numbers as bondsim prints them: SI prefixes, six significant digits (src/output/mod.rs).

const PREFIXES = [
  [1e12, "T"], [1e9, "G"], [1e6, "M"], [1e3, "k"], [1, ""],
  [1e-3, "m"], [1e-6, "u"], [1e-9, "n"], [1e-12, "p"],
];

// Units that take no prefix in bondsim's output either.
const PLAIN = new Set(["", "rad", "rad/s", "kg*m^2", "N*m*s/rad", "V*s/rad", "N*s/m", "kg"]);

// A value in the unit the model writes it in (`written`: {unit, scale}, scale = SI per unit),
// else as formatSI does.
export function formatWritten(value, written, unit, digits = 6) {
  if (!written || !Number.isFinite(value)) return formatSI(value, unit, digits);
  return `${String(Number((value / written.scale).toPrecision(digits)))} ${written.unit}`;
}

export function formatSI(value, unit = "", digits = 6) {
  // A parameter's dimension 1/s is read as a frequency.
  if (unit === "1/s") unit = "Hz";
  if (value === null || value === undefined) return "–";
  if (!Number.isFinite(value)) return `${value} ${unit}`.trim();
  const trim = (x) => String(Number(x.toPrecision(digits)));
  if (value === 0 || PLAIN.has(unit) || unit.includes("*") || unit.includes("^")) {
    const a = Math.abs(value);
    const s = a !== 0 && (a < 1e-3 || a >= 1e6) ? value.toExponential(digits - 1).replace(/\.?0+e/, "e") : trim(value);
    return `${s} ${unit}`.trim();
  }
  const a = Math.abs(value);
  for (const [scale, p] of PREFIXES) {
    if (a >= scale * 0.9999995) return `${trim(value / scale)} ${p}${unit}`;
  }
  return `${value.toExponential(digits - 1)} ${unit}`;
}
