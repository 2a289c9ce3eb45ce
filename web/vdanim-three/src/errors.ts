/**
 * The one error the core throws for bad input: what was wrong and what to do, as vdanim's
 * Python `InputError` says it. Thrown at the boundary (parsing exported data, building a
 * pose set) and by the per-frame calls for arguments no correct caller passes (a zero
 * direction, weights that do not sum to 1).
 */
export class InputError extends Error {
  constructor(message: string) {
    super(message);
    this.name = "InputError";
  }
}

/** A finite number (not NaN or ±Infinity). */
export function isFiniteNumber(x: unknown): x is number {
  return typeof x === "number" && Number.isFinite(x);
}
