// What gait.html takes from three.js, bundled by scripts/vendor-three.sh into three.min.js
// (a global `THREE` with just these, tree-shaken and minified; three's MIT licence header kept).
export {
  BoxGeometry,
  Color,
  DirectionalLight,
  GridHelper,
  HemisphereLight,
  Mesh,
  MeshStandardMaterial,
  OrthographicCamera,
  PerspectiveCamera,
  Scene,
  Vector3,
  WebGLRenderer,
} from 'three';
export { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
