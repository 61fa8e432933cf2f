// A tiny static HTTP server for the browser tests (node built-ins only).
//
//   /three/...  -> tests/browser/node_modules/three/...
//   /data/...   -> the directory given as dataDir (a temp dir holding the .glb)
//   /frames/... -> the directory given as framesDir (decoded frames), if any
//   /...        -> tests/browser/...
//
// Listens on 127.0.0.1 on a free port; GET and HEAD only; no directory
// listings; paths that leave their root are refused.
import http from 'node:http';
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const HERE = path.dirname(fileURLToPath(import.meta.url));
export const BROWSER_DIR = path.resolve(HERE, '..');

const TYPES = {
  '.html': 'text/html; charset=utf-8',
  '.js': 'text/javascript; charset=utf-8',
  '.mjs': 'text/javascript; charset=utf-8',
  '.json': 'application/json',
  '.glb': 'model/gltf-binary',
  '.gltf': 'model/gltf+json',
  '.bin': 'application/octet-stream',
  '.png': 'image/png',
  '.jpg': 'image/jpeg',
  '.jpeg': 'image/jpeg',
  '.wasm': 'application/wasm',
};

function resolveUnder(root, rel) {
  const full = path.resolve(root, '.' + path.posix.normalize('/' + rel));
  if (full !== root && !full.startsWith(root + path.sep)) return null;
  return full;
}

/** Starts the server; resolves to {url, close()}. */
export function startServer({ dataDir, framesDir }) {
  const roots = [
    ['/three/', path.join(BROWSER_DIR, 'node_modules', 'three')],
    ['/data/', path.resolve(dataDir)],
    ...(framesDir ? [['/frames/', path.resolve(framesDir)]] : []),
    ['/', BROWSER_DIR],
  ];
  const server = http.createServer((req, res) => {
    const send = (code, body, type = 'text/plain; charset=utf-8') => {
      res.writeHead(code, { 'Content-Type': type, 'Cache-Control': 'no-store' });
      res.end(req.method === 'HEAD' ? undefined : body);
    };
    if (req.method !== 'GET' && req.method !== 'HEAD') return send(405, 'method not allowed\n');
    let pathname;
    try {
      pathname = decodeURIComponent(new URL(req.url, 'http://localhost').pathname);
    } catch {
      return send(400, 'bad request\n');
    }
    if (pathname === '/') pathname = '/page.html';
    if (pathname === '/favicon.ico') return send(204, '');
    const [prefix, root] = roots.find(([p]) => pathname.startsWith(p));
    const file = resolveUnder(root, pathname.slice(prefix.length));
    if (!file) return send(403, 'forbidden\n');
    fs.stat(file, (err, st) => {
      if (err || !st.isFile()) return send(404, `not found: ${pathname}\n`);
      res.writeHead(200, {
        'Content-Type': TYPES[path.extname(file).toLowerCase()] || 'application/octet-stream',
        'Content-Length': st.size,
        'Cache-Control': 'no-store',
      });
      if (req.method === 'HEAD') return res.end();
      const stream = fs.createReadStream(file);
      stream.on('error', () => res.destroy());
      stream.pipe(res);
    });
  });
  // Keep-alive sockets would hold close() open; drop them when closing.
  const sockets = new Set();
  server.on('connection', (s) => { sockets.add(s); s.on('close', () => sockets.delete(s)); });
  return new Promise((resolve, reject) => {
    server.once('error', reject);
    server.listen(0, '127.0.0.1', () => {
      const { port } = server.address();
      resolve({
        url: `http://127.0.0.1:${port}`,
        close: () => new Promise((done) => {
          for (const s of sockets) s.destroy();
          server.close(() => done());
        }),
      });
    });
  });
}
