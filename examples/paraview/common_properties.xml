<InputProperty name="Input" command="SetInputConnection">
        <ProxyGroupDomain name="groups"><Group name="sources"/><Group name="filters"/></ProxyGroupDomain>
        <DataTypeDomain name="input_type" composite_data_supported="0"><DataType value="vtkDataSet"/></DataTypeDomain>
        <Documentation>A structured or unstructured grid, image or rectilinear data, or a point cloud, with a
          point scalar (multi-block data: apply Merge Blocks first).</Documentation>
      </InputProperty>
      <StringVectorProperty name="ScalarArray" command="SetParameter" initial_string="ScalarArray"
                            number_of_elements="1" default_values="">
        <Documentation>The point array with the values (empty: the active scalars, else the first).</Documentation>
      </StringVectorProperty>
      <IntVectorProperty name="Method" command="SetParameter" initial_string="Method" number_of_elements="1"
                         default_values="0">
        <EnumerationDomain name="enum">
          <Entry value="0" text="default"/><Entry value="1" text="lm"/><Entry value="2" text="praxis"/>
          <Entry value="3" text="pca"/><Entry value="4" text="isotropic"/>
        </EnumerationDomain>
        <Documentation>Kernel shapes (egk fit --method; default: egk's default).</Documentation>
      </IntVectorProperty>
      <IntVectorProperty name="Ghosts" command="SetParameter" initial_string="Ghosts" number_of_elements="1"
                         default_values="1">
        <BooleanDomain name="bool"/>
        <Documentation>Mirrored ghost points at the boundary (off = egk fit --no-ghosts).</Documentation>
      </IntVectorProperty>
      <StringVectorProperty name="PackageFolder" command="SetParameter" initial_string="PackageFolder"
                            number_of_elements="1" default_values="">
        <Documentation>Folder that holds the egk Python package (empty: ParaView's Python finds it).</Documentation>
      </StringVectorProperty>
