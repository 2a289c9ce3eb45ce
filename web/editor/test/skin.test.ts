import { describe, expect, it } from "vitest";
import * as THREE from "three";
import { skinMaterial, type SkinLights } from "../src/gl";

const LIGHTS: SkinLights = { sky: 0xffffff, ground: 0x667788, hemisphere: 1.6, sun: 0xffffff,
                             sunIntensity: 1.4, sunPosition: [2, 4, 3] };

describe("the skin material (lit per vertex)", () => {
  it("lights one side of closed parts, both sides of open ones", () => {
    const front = skinMaterial(0xd9b98c, LIGHTS, THREE.FrontSide);
    const both = skinMaterial(0xd9b98c, LIGHTS, THREE.DoubleSide);
    expect(front.side).toBe(THREE.FrontSide);
    expect(front.defines).not.toHaveProperty("TWO_SIDED");
    expect(both.side).toBe(THREE.DoubleSide);
    expect(both.defines).toHaveProperty("TWO_SIDED");
    // both branches of the shader declare what the other reads
    expect(both.fragmentShader).toContain("gl_FrontFacing");
    expect(both.vertexShader).toMatch(/#ifdef TWO_SIDED[\s\S]*vBack = shade\(-n\)/);
  });

  it("takes the lights in three.js's linear working space, intensities folded in", () => {
    const m = skinMaterial(0xd9b98c, LIGHTS, THREE.FrontSide);
    const u = m.uniforms;
    const lin = new THREE.Color(0xd9b98c);       // sRGB hex → linear (ColorManagement)
    expect(u.albedo.value.r).toBeCloseTo(lin.r, 12);
    expect(u.albedo.value.r).toBeLessThan(0xd9 / 255);   // linear, not the hex's sRGB value
    expect(u.ground.value.b).toBeCloseTo(1.6 * new THREE.Color(0x667788).b, 12);
    expect(u.sky.value.g).toBeCloseTo(1.6, 12);
    expect(u.sun.value.r).toBeCloseTo(1.4, 12);
    const d = u.sunDir.value as THREE.Vector3;
    expect(d.length()).toBeCloseTo(1, 12);
    expect(d.x / d.y).toBeCloseTo(0.5, 12);
    expect(d.z / d.y).toBeCloseTo(0.75, 12);
  });
});
