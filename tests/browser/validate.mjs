#!/usr/bin/env node
// Runs the Khronos glTF validator (npm gltf-validator) on each file given.
//
//   node tests/browser/validate.mjs [--json OUT.json] [--max-messages N] FILE.glb...
//
// Prints one line per file: the error / warning / info / hint counts and the
// first few error messages with their JSON pointers. Exit code: 0 when no file
// has an error, 1 when one has (or cannot be read / parsed), 2 on bad usage.
// --json writes {"validator": version, "reports": {FILE: full report}}.
import fs from 'node:fs';
import path from 'node:path';
import { createRequire } from 'node:module';

const require = createRequire(import.meta.url);
const validator = require('gltf-validator');

function usage(msg) {
  if (msg) console.error(`error: ${msg}`);
  console.error('usage: node validate.mjs [--json OUT.json] [--max-messages N] FILE.glb...');
  process.exit(2);
}

const files = [];
let jsonOut = null;
let maxMessages = 5;
const argv = process.argv.slice(2);
for (let i = 0; i < argv.length; ++i) {
  const a = argv[i];
  if (a === '--json') {
    if (i + 1 >= argv.length) usage('--json needs a file');
    jsonOut = argv[++i];
  } else if (a === '--max-messages') {
    maxMessages = Number(argv[++i]);
    if (!Number.isInteger(maxMessages) || maxMessages < 0) usage('--max-messages needs an integer >= 0');
  } else if (a === '-h' || a === '--help') {
    usage();
  } else if (a.startsWith('--')) {
    usage(`unknown option ${a}`);
  } else {
    files.push(a);
  }
}
if (files.length === 0) usage('no file given');

const SEVERITY = ['error', 'warning', 'info', 'hint'];

async function validateFile(file) {
  const bytes = new Uint8Array(fs.readFileSync(file));
  const dir = path.dirname(path.resolve(file));
  return validator.validateBytes(bytes, {
    uri: path.basename(file),
    maxIssues: 0, // unlimited
    writeTimestamp: false,
    // A .glb that references external files (it should not) gets them checked.
    externalResourceFunction: (uri) =>
      new Promise((resolve, reject) => {
        fs.readFile(path.resolve(dir, decodeURIComponent(uri)), (err, data) =>
          err ? reject(err.toString()) : resolve(new Uint8Array(data)));
      }),
  });
}

const reports = {};
let failed = false;
for (const file of files) {
  let report;
  try {
    report = await validateFile(file);
  } catch (e) {
    // Rejection: unreadable file or format not detected.
    console.log(`${file}: FAILED to validate: ${String(e).split('\n')[0]}`);
    reports[file] = { error: String(e) };
    failed = true;
    continue;
  }
  reports[file] = report;
  const is = report.issues;
  const errs = is.messages.filter((m) => m.severity === 0);
  let line = `${file}: ${is.numErrors} errors, ${is.numWarnings} warnings, ${is.numInfos} infos, ${is.numHints} hints`;
  if (is.truncated) line += ' (truncated)';
  const counts = {};
  for (const m of is.messages) if (m.severity !== 0) counts[m.code] = (counts[m.code] || 0) + 1;
  const codes = Object.entries(counts).map(([c, k]) => `${c} x${k}`);
  if (codes.length) line += ` [${codes.join(', ')}]`;
  if (errs.length > 0) {
    const shown = errs.slice(0, maxMessages)
      .map((m) => `[${m.code}] ${m.message}${m.pointer ? ` at ${m.pointer}` : ''}`);
    line += ': ' + shown.join('; ');
    if (errs.length > shown.length) line += `; ... ${errs.length - shown.length} more`;
  }
  console.log(line);
  if (is.numErrors > 0) failed = true;
}

if (jsonOut) {
  fs.writeFileSync(jsonOut, JSON.stringify({ validator: validator.version(), reports }, null, 2) + '\n');
}
process.exit(failed ? 1 : 0);
