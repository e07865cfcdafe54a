// Open an MCAP file the way Foxglove Studio opens a local file, with Foxglove Studio's own code.
//
//   node foxglove_open.cjs STUDIO_BASE_DIR FILE.mcap  ->  one JSON object on stdout
//
// STUDIO_BASE_DIR is the npm package @foxglove/studio-base (the last open-source Foxglove Studio,
// MPL-2.0), installed unmodified by tests/test_record_foxglove.py. Its assets/ are the webpack chunks
// the app ships; one of them is the worker that opens MCAP files (McapIterableSourceWorker: the MCAP
// reader @mcap/core, parseChannel / parseJsonSchema of @foxglove/mcap-support, the zstd/lz4
// decompressors). This file is not that code: it is the few lines of webpack runtime that let Node
// load those chunks as they are, and a driver that calls the worker's `initialize` (as the app does
// over comlink), then reads every message of every topic through the worker's message iterator.
//
// Printed: the worker's `initialize` result (topics with their schema names, datatype names,
// problems: one per channel that failed to parse) and, per topic, the messages read and the
// problems met while decoding them, plus the first message of each topic as decoded.
"use strict";
const fs = require("fs");
const path = require("path");

const [pkgDir, file] = process.argv.slice(2);
const assets = path.join(pkgDir, "assets");
const CHUNK_GLOBAL = "webpackChunk_foxglove_studio_base";

// -- which chunk file holds which module (the main bundle index.js is the app UI: never loaded) ----
const where = new Map();
const sources = new Map();
for (const name of fs.readdirSync(assets)) {
  if (!name.endsWith(".js") || name === "index.js") continue;
  const text = fs.readFileSync(path.join(assets, name), "utf8");
  sources.set(name, text);
  for (const m of text.matchAll(/^\/\*\*\*\/ (\d+):$/gm)) if (!where.has(m[1])) where.set(m[1], name);
}
const workerChunk = [...sources.keys()].find((n) => {
  const s = sources.get(n);
  return s.includes("McapIterableSourceWorker.worker.ts") && s.includes("../mcap-support/src/parseChannel.ts");
});
if (!workerChunk) throw new Error("no MCAP worker chunk in " + assets);
const workerText = sources.get(workerChunk);
const workerId = /^\/\*\*\*\/ (\d+):$/m.exec(workerText)[1];
// the worker hands `initialize` to comlink's expose (mangled export name in the bundle's comment)
const comlinkId = /var (\w+) = __webpack_require__\((\d+)\);\n[^\n]*\n?/.exec(
  workerText.slice(workerText.indexOf("comlink/dist/esm/comlink.mjs")))[2];
const exposeKey = /comlink\/\* expose \*\/\.(\w+)\(initialize\)/.exec(workerText)[1];

// -- the webpack runtime (what webpack's bootstrap provides to every module) ----------------------
const modules = {};
const cache = {};
const loaded = new Set();
function loadChunkFile(name) {
  if (loaded.has(name)) return;
  loaded.add(name);
  // a chunk file is `(self[CHUNK_GLOBAL] = ...).push([[ids], {id: factory}])`
  new Function("self", sources.get(name))(globalThis);
}
globalThis[CHUNK_GLOBAL] = [];
globalThis[CHUNK_GLOBAL].push = (entry) => Object.assign(modules, entry[1]);
let exposed;
function req(id) {
  id = String(id);
  if (cache[id]) return cache[id].exports;
  if (!modules[id]) {
    if (!where.has(id)) throw new Error(`webpack module ${id} is in no chunk`);
    loadChunkFile(where.get(id));
  }
  const module = (cache[id] = { id, loaded: false, exports: {} });
  modules[id].call(module.exports, module, module.exports, req);
  module.loaded = true;
  if (id === comlinkId) {
    // comlink.expose would wait for a worker's postMessage; take the exposed function instead
    const real = module.exports;
    module.exports = new Proxy(real, {
      get: (t, k) => (k === exposeKey ? (fn) => { exposed = fn; } : t[k]),
    });
  }
  return module.exports;
}
req.m = modules;
req.c = cache;
req.o = (obj, key) => Object.prototype.hasOwnProperty.call(obj, key);
req.d = (exports, getters) => {
  for (const key in getters) {
    if (req.o(getters, key) && !req.o(exports, key)) {
      Object.defineProperty(exports, key, { enumerable: true, get: getters[key] });
    }
  }
};
req.r = (exports) => {
  if (typeof Symbol !== "undefined" && Symbol.toStringTag) {
    Object.defineProperty(exports, Symbol.toStringTag, { value: "Module" });
  }
  Object.defineProperty(exports, "__esModule", { value: true });
};
req.n = (module) => {
  const getter = module && module.__esModule ? () => module["default"] : () => module;
  req.d(getter, { a: getter });
  return getter;
};
req.t = function (value, mode) {
  if (mode & 1) value = this(value);
  if (mode & 8) return value;
  if (typeof value === "object" && value) {
    if (mode & 4 && value.__esModule) return value;
    if (mode & 16 && typeof value.then === "function") return value;
  }
  const ns = Object.create(null);
  req.r(ns);
  const def = {};
  for (let cur = mode & 2 && value; typeof cur == "object" && cur && cur !== Object.prototype;
    cur = Object.getPrototypeOf(cur)) {
    Object.getOwnPropertyNames(cur).forEach((key) => (def[key] = () => value[key]));
  }
  def["default"] = () => value;
  req.d(ns, def);
  return ns;
};
// chunks load on demand from the same folder (modules are found by id, so this only has to succeed)
req.e = () => Promise.resolve();
req.g = globalThis;
req.p = path.join(assets, "/");
req.u = (chunkId) => chunkId + ".js";
req.nmd = (module) => { module.paths = []; if (!module.children) module.children = []; return module; };
req.hmd = req.nmd;
req.b = "file://" + path.join(assets, "/");

// the wasm decompressors fetch their .wasm by the path webpack gives them: serve it from the folder
const realFetch = globalThis.fetch;
globalThis.fetch = async (url, opts) => {
  const u = String(url);
  if (u.startsWith(assets) || u.startsWith("file://")) {
    const p = u.startsWith("file://") ? new URL(u).pathname : u;
    return new Response(fs.readFileSync(p), { headers: { "content-type": "application/wasm" } });
  }
  return realFetch(url, opts);
};
globalThis.self = globalThis;
globalThis.window = undefined;

async function main() {
  req(workerId);
  if (typeof exposed !== "function") throw new Error("the worker exposed no initialize()");
  const blob = await fs.openAsBlob(file);
  const source = exposed({ file: blob });
  const init = await source.initialize();
  const out = {
    studio_base: JSON.parse(fs.readFileSync(path.join(pkgDir, "package.json"), "utf8")).version,
    topics: init.topics.map((t) => ({ name: t.name, schemaName: t.schemaName })),
    datatypes: [...init.datatypes.keys()],
    problems: init.problems.map((p) => p.message),
    start: init.start, end: init.end,
    messages: {}, decode_problems: [], first: {},
  };
  const topics = init.topics.map((t) => t.name);
  if (topics.length) {
    for await (const r of source.messageIterator({ topics, start: init.start, end: init.end })) {
      if (r.type === "problem") {
        out.decode_problems.push(r.problem.message + (r.problem.error ? ": " + r.problem.error.message : ""));
      } else if (r.type === "message-event") {
        const t = r.msgEvent.topic;
        out.messages[t] = (out.messages[t] || 0) + 1;
        if (!(t in out.first)) out.first[t] = r.msgEvent.message;
      }
    }
  }
  process.stdout.write(JSON.stringify(out, (k, v) => (typeof v === "bigint" ? v.toString() : v)) + "\n");
}
main().catch((e) => { process.stderr.write(String(e && e.stack || e) + "\n"); process.exit(3); });
