<?xml version="1.0" encoding="utf-8"?>
<!-- The built-in `cornell` scene of bdpm (docs/scenes.md) written as a Mitsuba 3 scene:
     the same corners (OBJ files beside this one), materials, light and camera. Plain
     `diffuse` BSDFs are one-sided in Mitsuba as in bdpm, and `face_normals` keeps the
     flat shading of the built-in quads. Rendering it with Mitsuba 3 needs only the files
     in this directory. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="res" value="512"/>

    <integrator type="path">
        <integer name="max_depth" value="-1"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="39.3077"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world">
            <lookat origin="278, 273, -800" target="278, 273, -799" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <bsdf type="diffuse" id="white">
        <rgb name="reflectance" value="0.725, 0.71, 0.68"/>
    </bsdf>
    <bsdf type="diffuse" id="red">
        <rgb name="reflectance" value="0.63, 0.065, 0.05"/>
    </bsdf>
    <bsdf type="diffuse" id="green">
        <rgb name="reflectance" value="0.14, 0.45, 0.091"/>
    </bsdf>
    <bsdf type="diffuse" id="black">
        <rgb name="reflectance" value="0"/>
    </bsdf>

    <!-- floor, ceiling, back wall -->
    <shape type="obj">
        <string name="filename" value="cbox_white.obj"/>
        <boolean name="face_normals" value="true"/>
        <ref id="white"/>
    </shape>
    <shape type="obj">
        <string name="filename" value="cbox_green.obj"/>
        <boolean name="face_normals" value="true"/>
        <ref id="green"/>
    </shape>
    <shape type="obj">
        <string name="filename" value="cbox_red.obj"/>
        <boolean name="face_normals" value="true"/>
        <ref id="red"/>
    </shape>
    <shape type="obj">
        <string name="filename" value="cbox_short.obj"/>
        <boolean name="face_normals" value="true"/>
        <ref id="white"/>
    </shape>
    <shape type="obj">
        <string name="filename" value="cbox_tall.obj"/>
        <boolean name="face_normals" value="true"/>
        <ref id="white"/>
    </shape>
    <shape type="obj">
        <string name="filename" value="cbox_light.obj"/>
        <boolean name="face_normals" value="true"/>
        <ref id="black"/>
        <emitter type="area">
            <rgb name="radiance" value="17, 12, 4"/>
        </emitter>
    </shape>
</scene>
