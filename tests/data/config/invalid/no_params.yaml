# expect: quadsim: missing field `ros__parameters`
quadsim: {}
