// three.js (npm three, installed by setup.sh into build/node) parses egk's KHR_gaussian_splatting glb:
//   node gltf_threejs.mjs NODE_MODULES SPLATS.glb KERNELS.ply
// 1. GLTFLoader alone (no splat plugin): one THREE.Points whose geometry has the extension's attributes
//    (three lower-cases unknown semantics), one splat per kernel of the PLY written by the same run, the
//    extension object kept in userData.gltfExtensions and extensionsUsed; each splat's position, scale,
//    rotation, opacity and SH0 agree with the PLY exporter's (an independent writer: log scales, logit
//    opacity, w-first quaternions in egk's +Z-up frame).
// 2. GLTFLoader with three's GLTFGaussianSplatLoaderExtension: one GaussianSplat of the same count whose
//    covariances (three's reading of the extension's rotation and scale) are the PLY's R diag(sigma^2) R^T
//    carried into glTF's frame.
// Prints one line per check and 'N passed, M failed'; exits 1 on any failure.
import { readFileSync } from 'node:fs';
import { pathToFileURL } from 'node:url';

const [nodeModules, glbPath, plyPath] = process.argv.slice(2);
const three = (file) => import(pathToFileURL(`${nodeModules}/three/examples/jsm/${file}`).href);
const { GLTFLoader } = await three('loaders/GLTFLoader.js');
const { GLTFGaussianSplatLoaderExtension } = await three('loaders/GLTFGaussianSplatLoaderExtension.js');

let passed = 0, failed = 0;
function check(ok, what) {
  console.log(`${ok ? 'ok  ' : 'FAIL'} ${what}`);
  ok ? ++passed : ++failed;
}

// The PLY exporter's splats: binary little-endian float32 rows of 62 properties (write_ply.cpp's layout).
function readPly(path) {
  const bytes = readFileSync(path);
  const end = bytes.indexOf('end_header\n');
  const header = bytes.subarray(0, end).toString('latin1');
  const count = Number(/element vertex (\d+)/.exec(header)[1]);
  const names = [...header.matchAll(/property float (\S+)/g)].map((m) => m[1]);
  const body = bytes.subarray(end + 'end_header\n'.length);
  const view = new DataView(body.buffer, body.byteOffset, body.byteLength);
  const row = (i) => Object.fromEntries(names.map((name, k) => [name, view.getFloat32(4 * (i * names.length + k), true)]));
  return { count, row };
}

function parse(plugin) {
  const loader = new GLTFLoader();
  if (plugin) loader.register((parser) => new GLTFGaussianSplatLoaderExtension(parser));
  const data = readFileSync(glbPath);
  const buffer = data.buffer.slice(data.byteOffset, data.byteOffset + data.byteLength);
  return new Promise((resolve, reject) => loader.parse(buffer, '', resolve, reject));
}

// Quaternion product a b, both (w, x, y, z).
function multiply(a, b) {
  return [a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3], a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
          a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1], a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]];
}

const ply = readPly(plyPath);
const gltf = await parse(false);
const points = [];
gltf.scene.traverse((object) => { if (object.isPoints) points.push(object); });
check(points.length === 1, `one THREE.Points object (found ${points.length})`);
const geometry = points[0].geometry;
const names = ['position', 'color', 'khr_gaussian_splatting:rotation', 'khr_gaussian_splatting:scale',
               'khr_gaussian_splatting:opacity', 'khr_gaussian_splatting:sh_degree_0_coef_0'];
check(names.every((name) => geometry.getAttribute(name) !== undefined) &&
      Object.keys(geometry.attributes).length === names.length,
      `attributes ${Object.keys(geometry.attributes).sort().join(', ')}`);
const count = geometry.getAttribute('position').count;
check(count === ply.count && names.every((name) => geometry.getAttribute(name).count === count),
      `${count} splats in every attribute, the PLY's ${ply.count}`);
const extension = points[0].userData.gltfExtensions?.KHR_gaussian_splatting;
check(extension?.kernel === 'ellipse' && extension?.colorSpace === 'srgb_rec709_display',
      `userData.gltfExtensions.KHR_gaussian_splatting = ${JSON.stringify(extension)}`);
check(gltf.parser.json.extensionsUsed?.includes('KHR_gaussian_splatting') &&
      !(gltf.parser.json.extensionsRequired ?? []).includes('KHR_gaussian_splatting'),
      'KHR_gaussian_splatting in extensionsUsed, not in extensionsRequired');

// egk (x, y, z) is glTF (x, z, -y): a rotation by -90 degrees about x, the quaternion (cos 45, -sin 45, 0, 0).
const axisChange = [Math.SQRT1_2, -Math.SQRT1_2, 0, 0];
const attribute = (name) => geometry.getAttribute(name);
const worst = { position: 0, scale: 0, rotation: 0, opacity: 0, sh0: 0 };
for (let i = 0; i < count; ++i) {
  const k = ply.row(i);
  const p = attribute('position');
  const expected = [k.x, k.z, -k.y];
  [p.getX(i), p.getY(i), p.getZ(i)].forEach((v, a) => { worst.position = Math.max(worst.position, Math.abs(v - expected[a])); });
  const s = attribute('khr_gaussian_splatting:scale');
  [s.getX(i), s.getY(i), s.getZ(i)].forEach((v, a) => {
    const sigma = Math.exp(k[`scale_${a}`]);
    worst.scale = Math.max(worst.scale, Math.abs(v - sigma) / sigma);
  });
  const r = attribute('khr_gaussian_splatting:rotation');
  const q = multiply(axisChange, [k.rot_0, k.rot_1, k.rot_2, k.rot_3]);
  const dot = r.getW(i) * q[0] + r.getX(i) * q[1] + r.getY(i) * q[2] + r.getZ(i) * q[3];  // +-1: one rotation
  worst.rotation = Math.max(worst.rotation, 1 - Math.abs(dot));
  const alpha = 1 / (1 + Math.exp(-k.opacity));
  worst.opacity = Math.max(worst.opacity, Math.abs(attribute('khr_gaussian_splatting:opacity').getX(i) - alpha));
  const dc = attribute('khr_gaussian_splatting:sh_degree_0_coef_0');
  [dc.getX(i), dc.getY(i), dc.getZ(i)].forEach((v, c) => { worst.sh0 = Math.max(worst.sh0, Math.abs(v - k[`f_dc_${c}`])); });
}
check(worst.position < 1e-4 && worst.scale < 1e-5 && worst.rotation < 1e-6 && worst.opacity < 1e-5 &&
      worst.sh0 < 1e-5, `splats against the PLY's: largest differences ${JSON.stringify(worst)}`);

// three's own KHR_gaussian_splatting plugin (it renders only with WebGPURenderer; parsing needs no GPU).
try {
  const withPlugin = await parse(true);
  const splats = [];
  withPlugin.scene.traverse((object) => { if (object.isGaussianSplat) splats.push(object); });
  const splatGeometry = splats[0]?.splatGeometry;
  const instances = splatGeometry?.getAttribute('position').count;
  check(splats.length === 1 && instances === ply.count &&
        splats[0].userData.gltfExtensions?.KHR_gaussian_splatting?.kernel === 'ellipse',
        `GLTFGaussianSplatLoaderExtension: ${splats.length} GaussianSplat of ${instances} splats`);
  const covariance = splatGeometry.getAttribute('covariance');  // xx xy xz yy yz zz per splat
  let worstCovariance = 0;
  for (let i = 0; i < instances; ++i) {
    const k = ply.row(i);
    const [w, x, y, z] = [k.rot_0, k.rot_1, k.rot_2, k.rot_3];
    const R = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
               [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
               [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]];
    const variance = [0, 1, 2].map((a) => Math.exp(2 * k[`scale_${a}`]));
    const egk = (r, c) => R[r][0] * variance[0] * R[c][0] + R[r][1] * variance[1] * R[c][1] + R[r][2] * variance[2] * R[c][2];
    const axis = [0, 2, 1], sign = [1, 1, -1];  // glTF axis g is egk's axis[g] times sign[g]
    const gl = (r, c) => sign[r] * sign[c] * egk(axis[r], axis[c]);
    const expected = [gl(0, 0), gl(0, 1), gl(0, 2), gl(1, 1), gl(1, 2), gl(2, 2)];
    const largest = Math.max(...variance);
    expected.forEach((v, e) => { worstCovariance = Math.max(worstCovariance, Math.abs(covariance.array[6 * i + e] - v) / largest); });
  }
  check(worstCovariance < 1e-4, `three's covariances against the PLY's: largest difference ${worstCovariance.toExponential(2)} of sigma^2`);
} catch (error) {
  check(false, `GLTFGaussianSplatLoaderExtension: ${error.message}`);
}
console.log(`${passed} passed, ${failed} failed`);
process.exit(failed ? 1 : 0);
