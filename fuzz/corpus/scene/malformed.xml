<scene version="3.0.0">
<shape type="cube">
<float name="x" value="$undefined"/>
</scene
