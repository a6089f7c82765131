<scene version="3.0.0">
    <sensor type="perspective"><film type="hdrfilm"><rfilter type="gaussian"/></film></sensor>
    <shape type="cylinder"/>
    <shape type="rectangle"><bsdf type="principled"/><emitter type="area"/></shape>
    <emitter type="spot"/>
    <shape type="rectangle"><bsdf type="diffuse"><texture name="reflectance" type="bitmap"/></bsdf></shape>
</scene>
