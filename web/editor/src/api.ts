/**
 * The editor's API client: JSON and binary requests to the server that serves the page
 * (same origin; the token cookie goes with every request, `credentials: "same-origin"`).
 * A refused request throws an {@link ApiError} carrying the server's message.
 */
import { unpack, type Unpacked } from "./binary";

export class ApiError extends Error {
  constructor(readonly status: number, message: string) {
    super(message);
    this.name = "ApiError";
  }
}

async function check(r: Response): Promise<Response> {
  if (r.ok) return r;
  let msg = `${r.status} ${r.statusText}`;
  try {
    const j = await r.json();
    if (j && typeof j.error === "string") msg = j.error;
  } catch { /* not JSON */ }
  throw new ApiError(r.status, msg);
}

export async function getJSON<T = any>(path: string): Promise<T> {
  const r = await check(await fetch(path, { credentials: "same-origin" }));
  return (await r.json()) as T;
}

export async function postJSON<T = any>(path: string, body: unknown = {}): Promise<T> {
  const r = await check(await fetch(path, {
    method: "POST", credentials: "same-origin",
    headers: { "Content-Type": "application/json" }, body: JSON.stringify(body),
  }));
  return (await r.json()) as T;
}

export async function getBinary(path: string): Promise<Unpacked> {
  const r = await check(await fetch(path, { credentials: "same-origin" }));
  return unpack(await r.arrayBuffer());
}

export async function postBinary(path: string, body: unknown): Promise<Unpacked> {
  const r = await check(await fetch(path, {
    method: "POST", credentials: "same-origin",
    headers: { "Content-Type": "application/json" }, body: JSON.stringify(body),
  }));
  return unpack(await r.arrayBuffer());
}

export const sketchPath = (name: string, rest = "") => `/api/sketch/${encodeURIComponent(name)}${rest}`;

/** The state of the server's background build of the shot (`build` in `/api/timeline`). */
export interface BuildState {
  state: "idle" | "building" | "done" | "failed";
  done?: number;
  total?: number;
  sketch?: string;
  seconds?: number;
  error?: string;
}

/** Words for a build's progress: "building the shot: 3 of 9 sketches (left) …". */
export function buildWords(b: BuildState): string {
  if (b.state !== "building") return b.state === "failed" ? `the shot's build failed: ${b.error}` : "shot built";
  if (!b.total) return "building the shot …";
  return `building the shot: ${b.done} of ${b.total} sketches${b.sketch ? ` (${b.sketch})` : ""} …`;
}

/**
 * GET `path` (an endpoint that answers while the shot is being built with only its `build`
 * state) until the build is over, telling `progress` of each state seen; resolves to the
 * answer with the shot's data (or its `error`).
 */
export async function untilBuilt<T = any>(path: string, progress: (b: BuildState) => void,
                                          everyMs = 250): Promise<T> {
  for (;;) {
    const j = await getJSON(path);
    const b = j.build as BuildState | undefined;
    if (!b || b.state !== "building" || j.error !== undefined) return j as T;
    progress(b);
    await new Promise((r) => setTimeout(r, everyMs));
  }
}
