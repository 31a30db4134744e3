// Writes source.ply: 520 Gaussians of SH degree 3 (two full 256-Gaussian chunks of the compressed
// PLY layout and a partial one), drawn from a fixed-seed generator so the file is reproducible.
// Run by make_fixtures.sh; node is only needed to regenerate the fixtures.
import { writeFileSync } from 'node:fs';

let state = 20261222n;
const next = () => {  // 64-bit LCG (Knuth's MMIX constants), top 53 bits as a double in [0, 1)
  state = (state * 6364136223846793005n + 1442695040888963407n) & 0xffffffffffffffffn;
  return Number(state >> 11n) / 2 ** 53;
};
const uniform = (a, b) => a + (b - a) * next();

const N = 520;
const names = ['x', 'y', 'z', 'f_dc_0', 'f_dc_1', 'f_dc_2'];
for (let i = 0; i < 45; ++i) names.push(`f_rest_${i}`);
names.push('opacity', 'scale_0', 'scale_1', 'scale_2', 'rot_0', 'rot_1', 'rot_2', 'rot_3');
const header = ['ply', 'format binary_little_endian 1.0', 'comment splatdeform format fixture (make_source.mjs)',
  `element vertex ${N}`, ...names.map(n => `property float ${n}`), 'end_header', ''].join('\n');
const data = new Float32Array(N * names.length);
for (let i = 0; i < N; ++i) {
  const row = [];
  // Positions: a blob of radius ~1.5 around (0.3, -0.2, 1), a few far out to widen chunk bounds.
  const far = i % 97 === 0 ? 6 : 1;
  row.push(0.3 + far * uniform(-1.5, 1.5), -0.2 + far * uniform(-1.5, 1.5), 1 + far * uniform(-1.5, 1.5));
  for (let c = 0; c < 3; ++c) row.push(uniform(-1.6, 1.6));
  for (let k = 0; k < 45; ++k) row.push(uniform(-0.35, 0.35));
  row.push(uniform(-4, 4));
  for (let c = 0; c < 3; ++c) row.push(uniform(-6, -0.5));
  const q = [uniform(-1, 1), uniform(-1, 1), uniform(-1, 1), uniform(-1, 1)];
  row.push(...q);
  data.set(row, i * names.length);
}
writeFileSync('source.ply', Buffer.concat([Buffer.from(header, 'ascii'), Buffer.from(data.buffer)]));
