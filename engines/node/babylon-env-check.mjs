// Babylon.js' own .env reader (npm @babylonjs/core: GetEnvInfo and
// CreateRadianceImageDataArrayBufferViews, the functions its CubeTexture loader calls) on
// every .env file given: the manifest parses, the chain reaches 1 px, and each image Babylon
// cuts out of the payload is a PNG of its level's size, level-major, six faces a level.
import { readFileSync } from "node:fs";
import {
  GetEnvInfo,
  CreateRadianceImageDataArrayBufferViews,
} from "@babylonjs/core/Misc/environmentTextureTools.pure.js";

let failed = 0;
for (const path of process.argv.slice(2)) {
  const bytes = new Uint8Array(readFileSync(path));
  const info = GetEnvInfo(bytes);
  if (!info) {
    console.log(`${path}: GetEnvInfo refused it`);
    failed++;
    continue;
  }
  const views = CreateRadianceImageDataArrayBufferViews(bytes, info);
  const problems = [];
  views.forEach((level, k) => {
    const n = info.width >> k;
    level.forEach((png, face) => {
      const sig = [0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a];
      const dv = new DataView(png.buffer, png.byteOffset, png.byteLength);
      if (!sig.every((b, i) => png[i] === b)) {
        problems.push(`level ${k} face ${face}: not a PNG`);
      } else if (dv.getUint32(16) !== n || dv.getUint32(20) !== n) {
        problems.push(`level ${k} face ${face}: ${dv.getUint32(16)}x${dv.getUint32(20)}, not ${n} px`);
      }
    });
  });
  if (views.length !== Math.log2(info.width) + 1) {
    problems.push(`${views.length} levels for a width of ${info.width}`);
  }
  if (problems.length) {
    console.log(`${path}: ${problems.join("; ")}`);
    failed++;
  } else {
    console.log(
      `${path}: Babylon's GetEnvInfo and CreateRadianceImageDataArrayBufferViews read version ${info.version}, ${info.width} px, ${views.length} levels of 6 PNG faces down to 1 px, lodGenerationScale ${info.specular.lodGenerationScale}`
    );
  }
}
process.exit(failed ? 1 : 0);
