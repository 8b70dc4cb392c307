// Engine-side checks of iblbake's files, sharing no code with iblbake:
//  - every KTX1 file of a `--profile filament` bake is first validated by a reader written
//    here from the KTX 1.1 specification, then loaded by Filament's own Ktx1Bundle (npm
//    `filament`, Filament compiled to WASM): cubemap, levels, size, the `sh` metadata (equal
//    to sh.txt), and every level's bytes as Filament hands them to the GPU; the texels
//    Filament shows at chosen directions are compared with the default bake's at cmgen's
//    orientation, C(s) = L(s.z, s.y, -s.x);
//  - every zstd-supercompressed KTX2 (a `--profile bevy` bake) is parsed by `ktx-parse` and
//    inflated by `zstddec`, and must equal, byte for byte, the same bake written without zstd.
//  - every KTX2 of the other bevy bakes (B10G11R11, BC6H, each with zstd) is parsed by
//    `ktx-parse`, and every level inflates to the size its format and extent make.
// Usage: node check.mjs FILAMENT_DIR DEFAULT_DIR BEVY_ZSTD_DIR BEVY_PLAIN_DIR [BEVY_DIR...]
import fs from "node:fs";
import path from "node:path";
import { createRequire } from "node:module";
import { read as readKtx2 } from "ktx-parse";
import { ZSTDDecoder } from "zstddec";

const [filamentDir, defaultDir, bevyZstdDir, bevyPlainDir, ...otherBevyDirs] = process.argv.slice(2);
let passed = 0, failed = 0;
const check = (ok, what) => { if (ok) passed++; else { failed++; console.log("FAILED: " + what); } };

// ---- KTX 1.1, from the specification -------------------------------------------------
function readKtx1(bytes) {
  const id = [0xab, 0x4b, 0x54, 0x58, 0x20, 0x31, 0x31, 0xbb, 0x0d, 0x0a, 0x1a, 0x0a];
  if (bytes.length < 64 || id.some((b, i) => bytes[i] !== b)) throw new Error("not KTX1");
  const dv = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  const u = (o) => dv.getUint32(o, true);
  if (u(12) !== 0x04030201) throw new Error("endianness");
  const h = { glType: u(16), glTypeSize: u(20), glFormat: u(24), glInternalFormat: u(28),
    glBaseInternalFormat: u(32), width: u(36), height: u(40), depth: u(44), arrays: u(48),
    faces: u(52), levels: u(56), kvBytes: u(60) };
  let at = 64; const kv = {};
  const end = at + h.kvBytes;
  while (at < end) {
    const len = u(at); const entry = bytes.subarray(at + 4, at + 4 + len);
    const nul = entry.indexOf(0);
    const key = new TextDecoder().decode(entry.subarray(0, nul));
    let value = entry.subarray(nul + 1);
    if (value[value.length - 1] === 0) value = value.subarray(0, value.length - 1);
    kv[key] = new TextDecoder().decode(value);
    at += 4 + Math.ceil(len / 4) * 4;
  }
  const levels = [];
  for (let k = 0; k < Math.max(1, h.levels); k++) {
    const size = u(at); at += 4; const faces = [];
    for (let f = 0; f < h.faces; f++) {
      if (at + size > bytes.length) throw new Error("level " + k + " runs past the end");
      faces.push(bytes.subarray(at, at + size)); at += Math.ceil(size / 4) * 4;
    }
    levels.push(faces);
  }
  if (at !== bytes.length) throw new Error(`${bytes.length - at} trailing bytes`);
  return { h, kv, levels };
}

// Unsigned small floats of GL_UNSIGNED_INT_10F_11F_11F_REV (5-bit exponent, bias 15).
const smallFloat = (code, mbits) => {
  const e = code >> mbits, m = code & ((1 << mbits) - 1);
  return e === 0 ? (m / (1 << mbits)) * 2 ** -14 : (1 + m / (1 << mbits)) * 2 ** (e - 15);
};
const r11g11b10 = (w) => [smallFloat(w & 0x7ff, 6), smallFloat((w >>> 11) & 0x7ff, 6), smallFloat(w >>> 22, 5)];
const halfToFloat = (h) => {
  const s = h & 0x8000 ? -1 : 1, e = (h >> 10) & 31, m = h & 1023;
  return e === 0 ? s * m * 2 ** -24 : e === 31 ? NaN : s * (1 + m / 1024) * 2 ** (e - 15);
};

// The texel a GPU cube lookup with direction d reads (the GL/Vulkan face table).
function lookup(faces, n, [x, y, z]) {
  const ax = Math.abs(x), ay = Math.abs(y), az = Math.abs(z);
  let f, sc, tc, ma;
  if (ax >= ay && ax >= az) { ma = ax; if (x > 0) { f = 0; sc = -z; tc = -y; } else { f = 1; sc = z; tc = -y; } }
  else if (ay >= az) { ma = ay; if (y > 0) { f = 2; sc = x; tc = z; } else { f = 3; sc = x; tc = -z; } }
  else { ma = az; if (z > 0) { f = 4; sc = x; tc = -y; } else { f = 5; sc = -x; tc = -y; } }
  const idx = (c) => Math.min(n - 1, Math.floor((c / ma + 1) * 0.5 * n));
  return faces[f][idx(tc) * n + idx(sc)];
}

const dirs = Array.from({ length: 64 }, (_, i) => {
  const z = 1 - (2 * (i + 0.5)) / 64, phi = 2.399963 * i + 0.1, r = Math.sqrt(1 - z * z);
  return [r * Math.cos(phi), z, r * Math.sin(phi)];
});
const close = (a, b, rel) => {
  const m = Math.max(...a.map(Math.abs), ...b.map(Math.abs));
  return a.every((v, c) => Math.abs(v - b[c]) <= rel * m + 1e-6);
};

// The default bake's KTX2 (RGBA16F, no supercompression) through ktx-parse.
function defaultCube(file) {
  const k = readKtx2(new Uint8Array(fs.readFileSync(path.join(defaultDir, file))));
  return k.levels.map((l, i) => {
    const n = Math.max(1, k.pixelWidth >> i), b = l.levelData;
    const dv = new DataView(b.buffer, b.byteOffset, b.byteLength);
    return Array.from({ length: 6 }, (_, f) => Array.from({ length: n * n }, (_, t) => {
      const o = ((f * n * n) + t) * 8;
      return [0, 1, 2].map((c) => halfToFloat(dv.getUint16(o + 2 * c, true)));
    }));
  });
}

// ---- Filament ------------------------------------------------------------------------
const require = createRequire(import.meta.url);
const Filament = require("filament");
let M;
const extend = Filament.loadClassExtensions;
Filament.loadClassExtensions = function () { M = this; return extend.call(this); };
await new Promise((resolve) => Filament.init([], resolve));

const bake = JSON.parse(fs.readFileSync(path.join(filamentDir, "bake.json"), "utf8"));
const shTxt = fs.readFileSync(path.join(filamentDir, "sh.txt"), "utf8").trim().split("\n")
  .map((l) => l.slice(l.indexOf("(") + 1, l.indexOf(")")).split(",").map(Number));
check(shTxt.length === 9 && shTxt.every((v) => v.length === 3 && v.every(Number.isFinite)), "sh.txt has 9 finite RGB lines");
for (const [product, defaultFile] of [["specular", "specular.ktx2"], ["skybox", "skybox.ktx2"], ["irradiance", "irradiance.ktx2"]]) {
  const info = bake.products[product];
  if (!info) continue;
  const file = info.files[0].path;
  const bytes = new Uint8Array(fs.readFileSync(path.join(filamentDir, file)));
  const own = readKtx1(bytes); // validated before the WASM sees it: a bad file aborts it
  check(own.h.glInternalFormat === 0x8c3a && own.h.glType === 0x8c3a && own.h.glFormat === 0x1907,
    `${file}: R11F_G11F_B10F in cmgen's header form (glType 0x8C3A) / RGB`);
  const ktx = new M.Ktx1Bundle(M.Buffer(bytes));
  const levels = ktx.getNumMipLevels();
  check(ktx.isCubemap(), `${file}: Filament sees a cubemap`);
  check(levels === info.level_count, `${file}: Filament reads ${levels} levels, bake.json says ${info.level_count}`);
  const fi = ktx.info();
  check(fi.pixelWidth === info.face_size && fi.glInternalFormat === 0x8c3a, `${file}: Filament's info ${fi.pixelWidth} px, format ${fi.glInternalFormat}`);
  if (product === "specular") {
    const sh = ktx.getMetadata("sh").trim().split("\n").map((l) => l.trim().split(/\s+/).map(Number));
    check(sh.length === 9 && sh.every((v, i) => close(v, shTxt[i], 1e-5)), `${file}: Filament's sh metadata equals sh.txt`);
  }
  const reference = defaultCube(defaultFile);
  let same = 0, unrotated = 0, total = 0;
  for (let k = 0; k < levels; k++) {
    const blob = ktx.getCubeBlob(k);
    const n = Math.max(1, own.h.width >> k);
    const mine = own.levels[k];
    const joined = new Uint8Array(mine.reduce((s, f) => s + f.length, 0));
    let o = 0; for (const f of mine) { joined.set(f, o); o += f.length; }
    check(blob.length === joined.length && blob.every((b, i) => b === joined[i]), `${file} level ${k}: Filament's cube blob equals the file's six faces`);
    const faces = mine.map((f) => {
      const dv = new DataView(f.buffer, f.byteOffset, f.byteLength);
      return Array.from({ length: n * n }, (_, t) => r11g11b10(dv.getUint32(4 * t, true)));
    });
    // Levels of the default chain at this face size (the filament chain has other
    // roughness per level, so only the skybox and irradiance compare texel by texel).
    if (product === "specular" && k > 0) continue;
    const ref = reference[k];
    for (const s of dirs) {
      total++;
      const want = lookup(ref, n, [s[2], s[1], -s[0]]);
      same += close(lookup(faces, n, s), want, 0.02);
      unrotated += !close(lookup(faces, n, s), lookup(ref, n, s), 0.02);
    }
  }
  check(same === total, `${file}: ${same}/${total} directions show the default bake at (s.z, s.y, -s.x)`);
  check(unrotated * 4 > total, `${file}: only ${unrotated}/${total} directions differ without cmgen's rotation`);
  console.log(`${file}: Filament Ktx1Bundle cubemap, ${levels} levels, ${fi.pixelWidth} px; ${same}/${total} directions match the default bake at cmgen's orientation, ${unrotated} differ unrotated`);
  ktx.delete();
}

// ---- zstd KTX2 through ktx-parse + zstddec --------------------------------------------
const zstd = new ZSTDDecoder();
await zstd.init();
for (const name of fs.readdirSync(bevyZstdDir).filter((f) => f.endsWith(".ktx2")).sort()) {
  const k = readKtx2(new Uint8Array(fs.readFileSync(path.join(bevyZstdDir, name))));
  if (k.supercompressionScheme !== 2) continue;
  const plainName = name.replace("_zstd.ktx2", ".ktx2");
  const plain = readKtx2(new Uint8Array(fs.readFileSync(path.join(bevyPlainDir, plainName))));
  let ok = k.levels.length === plain.levels.length, packed = 0, raw = 0;
  k.levels.forEach((l, i) => {
    const inflated = zstd.decode(l.levelData, l.uncompressedByteLength);
    const want = plain.levels[i].levelData;
    packed += l.levelData.length; raw += inflated.length;
    ok = ok && inflated.length === want.length && inflated.every((b, j) => b === want[j]) && l.uncompressedByteLength === want.length;
  });
  check(ok, `${name}: inflated levels equal ${plainName}`);
  console.log(`${name}: ${k.levels.length} zstd levels inflate to ${plainName} byte for byte (${(raw / packed).toFixed(2)}x)`);
}

// Level sizes from the VkFormat and extent alone (KTX 2.0: levels inflate to exactly this).
const VK = { 122: ["B10G11R11_UFLOAT_PACK32", 4, 1], 123: ["E5B9G9R9_UFLOAT_PACK32", 4, 1], 143: ["BC6H_UFLOAT_BLOCK", 16, 4], 97: ["R16G16B16A16_SFLOAT", 8, 1] };
for (const dir of otherBevyDirs) {
  for (const name of fs.readdirSync(dir).filter((f) => f.endsWith(".ktx2") && !f.startsWith("brdf")).sort()) {
    const k = readKtx2(new Uint8Array(fs.readFileSync(path.join(dir, name))));
    const vk = VK[k.vkFormat];
    check(vk !== undefined && k.faceCount === 6 && k.supercompressionScheme === 2, `${name}: vkFormat ${k.vkFormat}, ${k.faceCount} faces, scheme ${k.supercompressionScheme}`);
    if (!vk) continue;
    const [fmt, bytes, block] = vk;
    let ok = true;
    k.levels.forEach((l, i) => {
      const n = Math.max(1, k.pixelWidth >> i), blocks = Math.ceil(n / block);
      const want = blocks * blocks * bytes * 6;
      const inflated = zstd.decode(l.levelData, l.uncompressedByteLength);
      ok = ok && inflated.length === want && l.uncompressedByteLength === want;
    });
    check(ok, `${name}: every level inflates to its ${fmt} size`);
    console.log(`${name}: ktx-parse reads ${fmt}, ${k.levels.length} zstd levels inflate to their ${fmt} sizes`);
  }
}

console.log(`engine-check: ${passed} passed, ${failed} failed`);
process.exit(failed > 0 ? 1 : 0);
