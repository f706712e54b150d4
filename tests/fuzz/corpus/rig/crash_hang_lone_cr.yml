%L:1'x
   rows: Mdt: d
'--
- 1
- [ 23
2, { : 1Â}
 r'tion_Çcoef,fic]
 
