// Runs one job under MicroPython (WebAssembly): JSON job on stdin -> JSON result on stdout.
// Job: {"files": {vm_path: text}, "binfiles": {vm_path: base64}, "sys_path": [dir, ...],
//       "code": str or "codes": [str, ...] (run one after another, each from the top level), "heapsize": bytes}
// The collector of this build only frees at the top level: gc.collect() inside one chunk takes
// effect before the next chunk starts (what tools/bench_ram.py relies on).
// Result: {"ok": bool, "stdout": str, "stderr": str, "error": traceback text or null}
let loadMicroPython;
try {
  ({ loadMicroPython } = await import("@micropython/micropython-webassembly-pyscript"));
} catch (e) {
  process.stderr.write(`mpvm_run: cannot load the MicroPython npm package (run make setup): ${e.message}\n`);
  process.exit(3);
}

const chunks = [];
for await (const c of process.stdin) chunks.push(c);
const job = JSON.parse(Buffer.concat(chunks).toString("utf8"));

const out = [], err = [];
const mp = await loadMicroPython({
  heapsize: job.heapsize || 4 * 1024 * 1024,
  linebuffer: false,
  stdout: (b) => out.push(Buffer.from(b)),
  stderr: (b) => err.push(Buffer.from(b)),
});

function mkdirs(dir) {
  let cur = "";
  for (const part of dir.split("/").filter(Boolean)) {
    cur += "/" + part;
    try { mp.FS.mkdir(cur); } catch (e) { /* already exists */ }
  }
}

const sysPath = job.sys_path || [];
sysPath.forEach(mkdirs);
for (const [path, text] of Object.entries(job.files || {})) {
  mkdirs(path.slice(0, path.lastIndexOf("/")));
  mp.FS.writeFile(path, text);
}
for (const [path, b64] of Object.entries(job.binfiles || {})) {
  mkdirs(path.slice(0, path.lastIndexOf("/")));
  mp.FS.writeFile(path, Buffer.from(b64, "base64"));
}

let error = null;
try {
  mp.runPython(`import sys\nsys.path[0:0] = ${JSON.stringify(sysPath)}\ndel sys`);
  for (const code of job.codes || [job.code]) mp.runPython(code);
} catch (e) {
  if (e.name !== "PythonError") throw e; // harness failure: non-zero exit
  error = e.message;
}
const text = (parts) => Buffer.concat(parts).toString("utf8");
process.stdout.write(JSON.stringify({ ok: error === null, stdout: text(out), stderr: text(err), error }) + "\n");
